// The closed loop from point clouds: a moving obstacle crossing the path is detected,
// tracked, avoided, and the vehicle returns to tracking; the report's scene; bad scenarios.
#include "helio/avoidance/simulator.hpp"

#include "helio/mapping/errors.hpp"
#include "support/cli.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <numbers>
#include <string>

namespace helio::avoidance {
namespace {

const std::string kData = HELIO_TEST_DATA_DIR "/avoidance/";

struct Loaded {
  DynamicScenario sc;
  planning::ScenarioWorld world;
};

Loaded load(const std::string& file) {
  Loaded r{load_dynamic_scenario(file), {}};
  r.world = planning::prism_world(r.sc.mission.prisms.value());  // every test scene is one
  return r;
}

TEST(Simulation, CrossingObstacleIsDetectedTrackedAvoidedAndLeft) {
  // Open field; a sphere (radius 4 m, 4 m/s south) crosses the straight 360 m route at
  // x = 200 m when the vehicle arrives there (t = 15 s). Without avoidance the vehicle flies
  // through it (global); with the hybrid law it passes with at least the safety distance,
  // the track's velocity error is small, and it is back on the path, tracking, at the goal.
  const Loaded run = load(kData + "crossing.json");
  const SimResult g = simulate(run.sc, run.world, SimMode::Global);
  EXPECT_GE(g.collisions, 1);
  EXPECT_LT(g.min_obstacle_distance_m, 0);

  const SimResult h = simulate(run.sc, run.world, SimMode::Hybrid);
  EXPECT_TRUE(h.reached_goal) << h.reason;
  EXPECT_EQ(h.collisions, 0);
  EXPECT_GE(h.min_obstacle_distance_m, run.sc.controller.safety_distance_m);
  EXPECT_GE(h.avoidance_switches, 1);  // switching law 1 fired
  ASSERT_FALSE(h.steps.empty());
  EXPECT_EQ(h.steps.back().mode, 0);  // switching law 2: tracking again
  int sensed = 0, avoiding = 0;
  for (const auto& st : h.steps) {
    sensed += st.sensor;
    avoiding += st.mode;
  }
  EXPECT_GT(sensed, 0);
  EXPECT_GT(avoiding, 0);
  // The last 5 s are back on the plan (within 2 m of its polyline; the lattice puts the
  // straight route at y = 102.5 m).
  ASSERT_GE(h.plan.size(), 2u);
  for (const auto& st : h.steps)
    if (st.t > h.time_s - 5) {
      EXPECT_LT(closest_on_path(h.plan, {st.x, st.y}).distance_m, 2.0) << "t = " << st.t;
    }
  // The obstacle's velocity (0, -4) m/s estimated from the clouds: rms error below 1 m/s.
  EXPECT_GT(h.velocity_error_rms_mps, 0);
  EXPECT_LT(h.velocity_error_rms_mps, 1.0);
}

TEST(Simulation, ReportSceneHybridSafeGlobalCollidesReactiveCostsMore) {
  // The report's claims (report.tex, Computer Simulations of the hybrid section): the hybrid
  // method reaches the goal without collision keeping the safety distance; the A* path
  // tracked blindly (global) hits the unknown obstacle; the purely reactive method uses
  // more energy than the hybrid one.
  const Loaded run = load(HELIO_ASSETS_DIR "/scenarios/report_dynamic_urban.json");
  const SimResult h = simulate(run.sc, run.world, SimMode::Hybrid);
  const SimResult g = simulate(run.sc, run.world, SimMode::Global);
  const SimResult r = simulate(run.sc, run.world, SimMode::Reactive);
  EXPECT_TRUE(h.reached_goal) << h.reason;
  EXPECT_EQ(h.collisions, 0);
  EXPECT_GE(h.min_obstacle_distance_m, run.sc.controller.safety_distance_m);
  EXPECT_GE(h.min_clearance_m, 0);
  EXPECT_GE(g.collisions, 1);
  EXPECT_LT(g.min_obstacle_distance_m, 0);
  EXPECT_LT(h.energy_used_j, r.energy_used_j);
  EXPECT_LT(h.energy_used_j - h.solar_gained_j, r.energy_used_j - r.solar_gained_j);
  // Energy bookkeeping: battery = capacity + gain - use while never clamped (capacity 750 J,
  // and the vehicle always uses more than it gains here: P_out 30 W > 22.8 W of sun).
  EXPECT_NEAR(h.battery_final_j, 750 + h.solar_gained_j - h.energy_used_j, 1e-6);
  EXPECT_NEAR(h.energy_used_j, 30 * h.time_s, 30 * 0.05 + 1e-9);
}

TEST(Simulation, MonteCarloCiRunHybridAtMostOnePercentGlobalCollides) {
  // docs/avoidance.md "Monte Carlo": the CI-sized run, random_scenario seeds 1..50. The
  // hybrid method collides in at most 1 % of the runs (0 of 50) and reaches every goal; the
  // plan tracked blindly collides in some.
  constexpr int kRuns = 50;
  const auto stats = monte_carlo(kRuns, 1, {SimMode::Hybrid, SimMode::Global});
  ASSERT_EQ(stats.size(), 2u);
  const MonteCarloStats& h = stats[0];
  const MonteCarloStats& g = stats[1];
  ASSERT_EQ(h.runs, kRuns);
  EXPECT_LE(h.collided, 0.01 * kRuns) << "hybrid collided in " << h.collided << " runs";
  EXPECT_EQ(h.reached, kRuns);
  EXPECT_GT(g.collided, 0);
}

TEST(Simulation, UnreachableGoalIsAnOutcomeNotACrash) {
  const Loaded run = load(kData + "unreachable_goal.json");
  const SimResult h = simulate(run.sc, run.world, SimMode::Hybrid);
  EXPECT_EQ(h.outcome, SimOutcome::NoPlan);
  EXPECT_FALSE(h.reached_goal);
  EXPECT_NE(h.reason.find("no_path"), std::string::npos) << h.reason;
  // Without a map the reactive mode just cannot get in: a time-out, not a crash.
  auto sc = run.sc;
  sc.sim.max_time_s = 60;
  const SimResult r = simulate(sc, run.world, SimMode::Reactive);
  EXPECT_EQ(r.outcome, SimOutcome::Timeout);
  EXPECT_FALSE(r.reached_goal);
}

/// The crossing scene, except that the map says unknown in the strip kHoleX0 <= x < kHoleX1
/// (every y and z) although the strip lies inside bounds(): a part of the map never observed.
constexpr double kHoleX0 = 100, kHoleX1 = 150;
class HoleInMap final : public shadow::Environment {
 public:
  explicit HoleInMap(std::shared_ptr<const shadow::Environment> base) : base_(std::move(base)) {}
  Eigen::AlignedBox3d bounds() const override { return base_->bounds(); }
  shadow::Occupancy occupancy(const Eigen::Vector3d& p) const override {
    if (p.x() >= kHoleX0 && p.x() < kHoleX1) return shadow::Occupancy::unknown;
    return base_->occupancy(p);
  }
  double clearance(const Eigen::Vector3d& p) const override { return base_->clearance(p); }
  bool sunlit(const Eigen::Vector3d& p, shadow::UtcTime t) const override {
    return base_->sunlit(p, t);
  }
  double solar_power(const shadow::Pose& pose, shadow::UtcTime t) const override {
    return base_->solar_power(pose, t);
  }
  shadow::SunPosition sun(shadow::UtcTime t) const override { return base_->sun(t); }

 private:
  std::shared_ptr<const shadow::Environment> base_;
};

TEST(Simulation, StepsWhereTheMapSaysUnknownAreLoggedNotCollisions) {
  // The recorder asks the environment's occupancy, not the map box: the reactive flight
  // (no plan, so the planner never sees the hole) crosses the hole inside the box, and every
  // step there, counted from the log, is a step outside the map.
  Loaded run = load(kData + "crossing.json");
  const SimResult plain = simulate(run.sc, run.world, SimMode::Reactive);
  EXPECT_TRUE(plain.reached_goal) << plain.reason;
  EXPECT_EQ(plain.steps_outside_map, 0);
  run.world.env = std::make_shared<HoleInMap>(run.world.env);
  const SimResult r = simulate(run.sc, run.world, SimMode::Reactive);
  EXPECT_TRUE(r.reached_goal) << r.reason;
  long in_hole = 0;
  for (const SimStep& st : r.steps) in_hole += st.x >= kHoleX0 && st.x < kHoleX1;
  EXPECT_GT(in_hole, 0);
  EXPECT_EQ(r.steps_outside_map, in_hole);
  EXPECT_EQ(r.collisions, plain.collisions);  // the hole hides no building
  EXPECT_EQ(r.summary_json("crossing")["time_outside_map_s"].get<double>(),
            double(in_hole) * run.sc.sim.dt_s);
}

TEST(Simulation, BadScenariosGiveClearMessages) {
  {
    const Loaded run = load(kData + "obstacle_on_vehicle.json");
    try {
      simulate(run.sc, run.world, SimMode::Hybrid);
      FAIL() << "obstacle on the vehicle accepted";
    } catch (const RangeError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("obstacle_on_vehicle.json"), std::string::npos) << m;
      EXPECT_NE(m.find("obstacles[0]"), std::string::npos) << m;
      EXPECT_NE(m.find("starts on the vehicle"), std::string::npos) << m;
    }
  }
  try {
    load_dynamic_scenario(kData + "sensor_range_zero.json");
    FAIL() << "sensor range 0 accepted";
  } catch (const RangeError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("sensor_range_zero.json"), std::string::npos) << m;
    EXPECT_NE(m.find("range_m"), std::string::npos) << m;
  }
  // Unknown keys are typos: rejected with the key's name.
  EXPECT_THROW(
      parse_dynamic_scenario(
          nlohmann::json::parse(
              R"({"bounds": {"min": [0,0,0], "max": [100,100,100]}, "sun": {"point": [0,0,1000]},
                      "prisms": [], "mission": {"start": [10,10,50], "goal": [90,90,50]},
                      "avoidance": {"sensr": {}}})"),
          "inline", "."),
      InputError);
}

TEST(Simulation, LongWayAndGuardParametersAreReadAndValidated) {
  // The named parameters of the long-way turn, the map guard and the recorder: read from the
  // scenario (degrees converted), and out-of-range values rejected naming the key.
  const std::string scene =
      R"({"bounds": {"min": [0,0,0], "max": [100,100,100]}, "sun": {"point": [0,0,1000]},
          "prisms": [], "mission": {"start": [10,10,50], "goal": [90,90,50]},
          "avoidance": {"controller": {"long_way_clearance_fraction": 0.5,
                                       "guard_probe_near_deg": 30, "guard_probe_far_deg": 60,
                                       "guard_probe_step_m": 0.5, "building_veto_step_m": 1},
                        "simulation": {"velocity_error_min_hits": 4,
                                       "velocity_error_gate_m": 2}}})";
  const DynamicScenario sc = parse_dynamic_scenario(nlohmann::json::parse(scene), "inline", ".");
  EXPECT_DOUBLE_EQ(sc.controller.long_way_clearance_fraction, 0.5);
  EXPECT_NEAR(sc.controller.guard_probe_near_rad, std::numbers::pi / 6, 1e-12);
  EXPECT_NEAR(sc.controller.guard_probe_far_rad, std::numbers::pi / 3, 1e-12);
  EXPECT_DOUBLE_EQ(sc.controller.guard_probe_step_m, 0.5);
  EXPECT_DOUBLE_EQ(sc.controller.building_veto_step_m, 1);
  EXPECT_EQ(sc.sim.velocity_error_min_hits, 4);
  EXPECT_DOUBLE_EQ(sc.sim.velocity_error_gate_m, 2);
  auto rejects = [](ControllerParams c, const std::string& key) {
    try {
      c.validate("here");
      ADD_FAILURE() << key << " accepted";
    } catch (const RangeError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  };
  ControllerParams c;
  c.long_way_clearance_fraction = 1.5;
  rejects(c, "long_way_clearance_fraction");
  c = ControllerParams{};
  c.guard_probe_near_rad = 2.0;  // beyond the far probe (pi / 2)
  rejects(c, "guard_probe_near_rad");
  c = ControllerParams{};
  c.guard_probe_far_rad = 4.0;
  rejects(c, "guard_probe_far_rad");
  c = ControllerParams{};
  c.guard_probe_step_m = 0;
  rejects(c, "guard_probe_step_m");
  c = ControllerParams{};
  c.building_veto_step_m = -1;
  rejects(c, "building_veto_step_m");
  SimParams p;
  p.velocity_error_min_hits = 0;
  EXPECT_THROW(p.validate("here"), RangeError);
}

/// Runs the helio binary; returns its exit code and its stderr.
std::pair<int, std::string> run_cli(const std::string& args) {
  const auto r = helio::test::run_cli(args);
  return {r.exit_code, r.err};
}

TEST(Simulation, CliReportsBadScenariosWithExitCode2) {
  const std::string out = testing::TempDir() + "/helio_sim_cli";
  const auto [code, err] = run_cli("simulate " + kData + "obstacle_on_vehicle.json --out " + out);
  EXPECT_EQ(code, 2) << err;
  EXPECT_NE(err.find("starts on the vehicle"), std::string::npos) << err;
  const auto [code2, err2] = run_cli("simulate " + kData + "sensor_range_zero.json --out " + out);
  EXPECT_EQ(code2, 2) << err2;
  EXPECT_NE(err2.find("range_m"), std::string::npos) << err2;
  // An unreachable goal is an outcome: exit code 1, no crash.
  const auto [code3, err3] = run_cli("simulate " + kData + "unreachable_goal.json --out " + out);
  EXPECT_EQ(code3, 1) << err3;
}

}  // namespace
}  // namespace helio::avoidance
