// The main job's low-sun mission (assets/scenarios/berlin_low_sun.json, docs/scenarios.md "The
// low-sun mission"): with the sun low, shadows of the Kreuzberg buildings lie across the direct
// route in the altitude band, and the battery cannot pay for the shortest path through them.
// Every metric is recomputed here by evaluate_path (the one exact evaluator: shadows at the
// position and time the vehicle is there) on pieces of at most 0.5 m, finer than the planners'
// own evaluation, so the claims do not rest on the planners' reports of themselves. The margins
// leave room for planners that only get better (any-angle shortcuts lower energy_optimal's
// energy and time_optimal's time; they cannot make astar's shortest path cheaper).
#include "helio/app/plan_output.hpp"
#include "helio/app/world.hpp"
#include "helio/planning/plan.hpp"
#include "helio/planning/scenario.hpp"
#include "support/files.hpp"

#include <gtest/gtest.h>

#include <filesystem>

namespace helio::app {
namespace {

using namespace helio::planning;

constexpr double kFinePieceM = 0.5;  ///< Independent evaluation: pieces of at most 0.5 m.

PathMetrics reevaluate(const ScenarioWorld& world, const PlanRequest& req, const PlanResult& r) {
  std::vector<Eigen::Vector3d> v;
  for (const auto& w : r.path) v.push_back(w.position);
  return evaluate_path(*world.env, req.vehicle, v, req.departure, kFinePieceM, nullptr);
}

struct Mission {
  MissionScenario scenario;
  ScenarioWorld world;
  PlanRequest request;
};

const Mission& mission() {
  static const Mission m = [] {
    Mission x;
    x.scenario = load_mission_scenario(HELIO_ASSETS_DIR "/scenarios/berlin_low_sun.json");
    x.world = load_world(x.scenario);
    x.request = make_request(x.scenario, x.world);
    // The claims are about paths, not speed: a wall-clock limit would make them depend on the
    // machine's load (the sanitizer build runs these searches several times slower).
    x.request.limits.max_planning_time_s = 1200;
    return x;
  }();
  return m;
}

/// energy_optimal, time_optimal and astar on the mission departing at `departure`.
std::vector<PlanResult> plan_three(const PlanRequest& req) {
  const auto& m = mission();
  const Lattice lattice(*m.world.env, lattice_spec_for(req));
  std::vector<PlanResult> results;
  for (const char* name : {"energy_optimal", "time_optimal", "astar"}) {
    auto q = req;
    q.planner = name;
    results.push_back(plan(*m.world.env, lattice, q));
    EXPECT_EQ(results.back().status, PlanStatus::Found) << name << ": " << results.back().reason;
  }
  return results;
}

/// The README's and docs' claims, each with its margin, on metrics recomputed independently.
void expect_claims(const PlanRequest& req, const std::vector<PlanResult>& results) {
  const auto& w = mission().world;
  const PathMetrics e = reevaluate(w, req, results[0]);
  const PathMetrics t = reevaluate(w, req, results[1]);
  const PathMetrics a = reevaluate(w, req, results[2]);
  EXPECT_LE(e.net_energy_j, 0.85 * a.net_energy_j) << "energy_optimal not 15 % below astar";
  EXPECT_LE(e.time_in_shadow_s + 10, a.time_in_shadow_s) << "shade: not 10 s less than astar";
  EXPECT_FALSE(a.feasible) << "astar's shortest path is affordable (battery min " << a.battery_min_j
                           << " J)";
  EXPECT_TRUE(e.feasible) << "battery min " << e.battery_min_j << " J";
  EXPECT_TRUE(t.feasible) << "battery min " << t.battery_min_j << " J";
  EXPECT_LE(t.flight_time_s, 0.99 * e.flight_time_s) << "time_optimal not 1 % faster";
}

TEST(LowSunMission, EnergyAwarePlanningAvoidsTheShadeTheShortestPathCannotAfford) {
  const auto& m = mission();
  const auto results = plan_three(m.request);
  ASSERT_EQ(results.size(), 3u);
  for (const auto& r : results) ASSERT_EQ(r.status, PlanStatus::Found);
  expect_claims(m.request, results);

  // The plots: compare_shadows.svg/.png hold the shadow layer met by each shown path.
  test::TempDir dir;
  write_compare_files(dir.path(), m.world, m.request, results, m.scenario.name);
  ASSERT_TRUE(std::filesystem::exists(dir.path() / "compare_shadows.png"));
  const std::string svg = test::read_file(dir.path() / "compare_shadows.svg");
  EXPECT_NE(svg.find("fill:rgb(20%,20%,45%)"), std::string::npos) << "no shadow cell drawn";
  const auto fig = shadow_passage_plot(m.world, results, m.request.vehicle, m.request.departure);
  ASSERT_EQ(fig.panels().size(), 4u);  // three maps and the battery panel
  for (std::size_t i = 0; i < 3; ++i) {
    bool layer = false;
    for (const auto& l : fig.panels()[i].legend())
      layer = layer || l.label == "shadow at the vehicle's altitude when it passes";
    EXPECT_TRUE(layer) << "map " << i << " has no shadow layer";
  }
}

TEST(LowSunMission, FiveMinutesEarlierOrLaterTheClaimsStillHold) {
  // Not a knife-edge: departures 20:40 and 20:50 CEST (docs/scenarios.md).
#ifdef HELIO_SANITIZER_BUILD
  // The same code paths as the test above at other departures: a claim about the scenario, not
  // about memory safety; under ASan it costs 3.5 minutes of CI.
  GTEST_SKIP() << "scenario robustness is checked in the release build";
#endif
  for (const double shift_s : {-300.0, 300.0}) {
    auto req = mission().request;
    req.departure.unix_s += shift_s;
    SCOPED_TRACE("departure shifted by " + std::to_string(shift_s) + " s");
    const auto results = plan_three(req);
    if (results.size() == 3 && results[0].status == PlanStatus::Found &&
        results[1].status == PlanStatus::Found && results[2].status == PlanStatus::Found)
      expect_claims(req, results);
  }
}

}  // namespace
}  // namespace helio::app
