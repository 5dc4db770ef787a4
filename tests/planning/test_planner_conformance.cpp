// Planner conformance (in the spirit of OMPL's PlannerTest): every planner of the registry,
// iterated over planner_registry(), through the same checks on small prism scenes. Truth is
// independent of the planners: PrismScene's closed-form occupancy sampled along every
// segment, and the metrics recomputed from the report's phase equations.
#include "helio/mapping/errors.hpp"
#include "helio/planning/plan.hpp"
#include "helio/planning/planner_registry.hpp"
#include "helio/planning/prism_scene.hpp"
#include "helio/planning/scenario.hpp"
#include "planning/wall_scene.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

using namespace helio::planning;

namespace {

constexpr double kResolutionM = 5;
constexpr double kSampleStepM = 0.05;  // collision sampling along segments
constexpr double kRelTol = 1e-9;

PrismSceneConfig scene(bool gap) { return helio::planning::test::wall_scene(gap); }

PlanRequest request(const PlannerInfo& p) {
  PlanRequest r;
  r.start = Eigen::Vector3d(12.5, 27.5, 20);  // lattice nodes: (i + 1/2) r, z_min + k r
  r.goal = Eigen::Vector3d(87.5, 32.5, 25);
  r.vehicle.z_min_m = 10;
  r.vehicle.z_max_m = 50;
  r.resolution_m = kResolutionM;
  r.planner = std::string(p.name);
  r.objective = p.objectives.front();
  r.limits.sampling_time_s = 1.0;
  if (p.needs_privacy) {
    PrivacyModel pm;  // one region far outside the map: no cost, no no-fly zone
    pm.centers.emplace_back(1000, 1000, 1000);
    pm.c1_m = 1;
    pm.c2_m = 2;
    r.privacy = pm;
  }
  return r;
}

PlanResult plan_no_throw(const PrismScene& env, const PlanRequest& r) {
  PlanResult res;
  EXPECT_NO_THROW(res = plan(env, r)) << r.planner;
  return res;
}

/// Every point of every segment (every 5 cm) is free and inside the altitude band.
void expect_collision_free(const PrismScene& env, const PlanRequest& r, const PlanResult& res) {
  for (std::size_t i = 0; i + 1 < res.path.size(); ++i) {
    const Eigen::Vector3d a = res.path[i].position, b = res.path[i + 1].position;
    const int n = std::max(1, static_cast<int>(std::ceil((b - a).norm() / kSampleStepM)));
    for (int k = 0; k <= n; ++k) {
      const Eigen::Vector3d q = a + (b - a) * (double(k) / n);
      ASSERT_FALSE(env.occupied(q))
          << res.planner << ": segment " << i << " hits at " << q.transpose();
      ASSERT_GE(q.z(), r.vehicle.z_min_m - 1e-9) << res.planner;
      ASSERT_LE(q.z(), r.vehicle.z_max_m + 1e-9) << res.planner;
    }
  }
}

/// Length, time and energy from the report's equations (tau = d_h/v + dz+/v_up + dz-/v_down,
/// E = P(v) d_h/v + P_up dz+/v_up + P_down dz-/v_down), gain eta S P_sd while lit (always
/// here), battery = capacity - net (consumption exceeds the harvest in every phase, so the
/// capacity clamp never acts).
void expect_metrics_recomputed(const PlanRequest& r, const PlanResult& res) {
  const VehicleParams& v = r.vehicle;
  double length = 0, time = 0, used = 0;
  for (std::size_t i = 0; i + 1 < res.path.size(); ++i) {
    const Eigen::Vector3d d = res.path[i + 1].position - res.path[i].position;
    const double dh = std::hypot(d.x(), d.y()), up = std::max(0.0, d.z()),
                 down = std::max(0.0, -d.z());
    length += d.norm();
    time += dh / v.speed_mps + up / v.climb_rate_mps + down / v.descent_rate_mps;
    used += v.power_cruise_w * dh / v.speed_mps + v.power_climb_w * up / v.climb_rate_mps +
            v.power_descent_w * down / v.descent_rate_mps;
  }
  const double gain = 0.2 * 0.3 * 380 * time;  // eta S P_sd = 22.8 W, all the time
  const auto& m = res.metrics;
  const auto near = [](double x, double ref) {
    return std::abs(x - ref) <= kRelTol * (1 + std::abs(ref));
  };
  EXPECT_TRUE(near(m.path_length_m, length))
      << res.planner << " " << m.path_length_m << " " << length;
  EXPECT_TRUE(near(m.flight_time_s, time)) << res.planner;
  EXPECT_TRUE(near(m.energy_used_j, used)) << res.planner;
  EXPECT_TRUE(near(m.solar_gained_j, gain)) << res.planner;
  EXPECT_TRUE(near(m.net_energy_j, used - gain)) << res.planner;
  EXPECT_TRUE(near(m.battery_final_j, v.battery_capacity_j - (used - gain))) << res.planner;
  EXPECT_EQ(m.feasible, v.battery_capacity_j - (used - gain) >= v.battery_min_j) << res.planner;
  EXPECT_EQ(m.time_in_shadow_s, 0.0) << res.planner;
  EXPECT_TRUE(near(res.path.back().time_s, time)) << res.planner;
}

}  // namespace

TEST(PlannerConformance, FoundPathsAreFreeStartAtStartEndAtGoalWithRecomputedMetrics) {
  const PrismScene env(scene(true));
  for (const auto& p : planner_registry()) {
    const PlanRequest r = request(p);
    const PlanResult res = plan_no_throw(env, r);
    ASSERT_EQ(res.status, PlanStatus::Found) << p.name << ": " << res.reason;
    EXPECT_EQ(res.planner, p.name);
    ASSERT_GE(res.path.size(), 2u) << p.name;
    // Start and goal are lattice nodes, so every planner must begin and end exactly there.
    EXPECT_LE((res.path.front().position - r.start).norm(), 1e-9) << p.name;
    EXPECT_LE((res.path.back().position - r.goal).norm(), 1e-9) << p.name;
    expect_collision_free(env, r, res);
    expect_metrics_recomputed(r, res);
  }
}

TEST(PlannerConformance, OccupiedOrOutsideEndpointsAreStatuses) {
  const PrismScene env(scene(true));
  const std::vector<Eigen::Vector3d> bad = {
      {50, 10, 20},     // inside the wall
      {150, 30, 20},    // outside the map
      {12.5, 27.5, 55}  // above the altitude band
  };
  for (const auto& p : planner_registry()) {
    for (const auto& q : bad) {
      auto r = request(p);
      r.start = q;
      EXPECT_EQ(plan_no_throw(env, r).status, PlanStatus::StartOccupied)
          << p.name << " " << q.transpose();
      r = request(p);
      r.goal = q;
      EXPECT_EQ(plan_no_throw(env, r).status, PlanStatus::GoalOccupied)
          << p.name << " " << q.transpose();
    }
  }
}

TEST(PlannerConformance, DisconnectedIsNoPathOrTimeOutForSamplingPlanners) {
  const PrismScene env(scene(false));
  for (const auto& p : planner_registry()) {
    auto r = request(p);
    r.limits.sampling_time_s = 0.2;
    const PlanResult res = plan_no_throw(env, r);
    // Sampling planners cannot prove that no path exists: they run out of time.
    EXPECT_EQ(res.status, p.on_lattice ? PlanStatus::NoPath : PlanStatus::TimeOut)
        << p.name << ": " << res.reason;
    EXPECT_TRUE(res.path.empty()) << p.name;
  }
}

// The label searches honour PlanLimits::max_planning_time_s however few nodes they expand (a
// clock sampled every 4096 expansions once let these short searches return Found).
TEST(PlannerConformance, PlanningTimeLimitIsTimeOutForLabelPlanners) {
  const PrismScene env(scene(true));
  constexpr double kTinyLimitS = 1e-6;
  // Exact time keys need a finite horizon; 20 % above the quickest flight keeps the exact
  // energy search (which does not stop at the goal) small.
  const PlanResult quickest = plan_no_throw(env, request(*find_planner("time_optimal")));
  ASSERT_EQ(quickest.status, PlanStatus::Found) << quickest.reason;
  const double horizon_s = 1.2 * quickest.path.back().time_s;
  for (const std::string name : {"energy_optimal", "time_optimal", "time_heuristic"}) {
    for (TimeModel model : {TimeModel::Static, TimeModel::Exact}) {
      auto r = request(*find_planner(name));
      r.time_model = model;
      r.limits.max_flight_time_s = horizon_s;
      const PlanResult free_run = plan_no_throw(env, r);
      ASSERT_EQ(free_run.status, PlanStatus::Found) << name << ": " << free_run.reason;
      // The search really takes longer than the limit, so the limit must stop it.
      ASSERT_GT(free_run.planning_time_ms, 1e3 * kTinyLimitS) << name;
      r.limits.max_planning_time_s = kTinyLimitS;
      const PlanResult limited = plan_no_throw(env, r);
      EXPECT_EQ(limited.status, PlanStatus::TimeOut)
          << name << " (time model " << int(model) << "): " << limited.reason;
      EXPECT_TRUE(limited.path.empty()) << name;
    }
  }
}

TEST(PlannerRegistry, OneDefaultPerObjectiveUniqueNamesAndUnknownNamesListed) {
  std::set<std::string_view> names;
  for (const auto& p : planner_registry()) {
    EXPECT_TRUE(names.insert(p.name).second) << p.name;
    EXPECT_FALSE(p.objectives.empty()) << p.name;
    EXPECT_FALSE(p.description.empty()) << p.name;
    EXPECT_NE(p.run, nullptr) << p.name;
  }
  for (Objective o : {Objective::Length, Objective::Energy, Objective::Time, Objective::Privacy}) {
    const auto n = std::count_if(
        planner_registry().begin(), planner_registry().end(),
        [&](const PlannerInfo& p) { return p.is_default && p.objectives.front() == o; });
    EXPECT_EQ(n, 1) << to_string(o);
  }
  EXPECT_EQ(default_planner(Objective::Energy).name, "energy_optimal");
  try {
    resolve_planner("warp_drive", Objective::Energy, false, "here");
    FAIL();
  } catch (const helio::RangeError& e) {
    for (const auto& p : planner_registry())
      EXPECT_NE(std::string(e.what()).find(std::string(p.name)), std::string::npos) << p.name;
  }
}

TEST(PlannerRegistry, EveryPlannerIsNamedInDocsPlanning) {
  std::ifstream in(std::string(HELIO_ASSETS_DIR) + "/../docs/planning.md");
  ASSERT_TRUE(in);
  std::stringstream s;
  s << in.rdbuf();
  for (const auto& p : planner_registry())
    EXPECT_NE(s.str().find("`" + std::string(p.name) + "`"), std::string::npos)
        << p.name << " is not named in docs/planning.md";
}
