// The reactive privacy baseline (avoidance/privacy_baseline.hpp) on the report's two privacy
// scenes: the map-less reactive flight reaches the goal without entering a no-fly zone, and
// the privacy-aware DP path costs no more privacy than it.
#include "helio/avoidance/privacy_baseline.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/planning/plan.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <string>

namespace helio::avoidance {
namespace {

TEST(PrivacyBaseline, ReactiveReachesGoalOutsideNoFlyAndDpCostsLess) {
  for (const char* file : {"report_privacy_2d.json", "report_privacy_3d.json"}) {
    const auto mission =
        planning::load_mission_scenario(std::string(HELIO_ASSETS_DIR) + "/scenarios/" + file);
    const auto world = planning::prism_world(mission.prisms.value());
    ASSERT_TRUE(mission.request.privacy.has_value()) << file;
    const planning::PrivacyModel& pm = *mission.request.privacy;

    const PrivacyBaseline b = fly_privacy_baseline(mission, world);
    EXPECT_TRUE(b.flight.reached_goal) << file << ": " << b.flight.reason;
    EXPECT_EQ(b.flight.collisions, 0) << file;  // no sphere core, no L-shaped block
    // Independent check of the no-fly constraint: F_j < 1 <=> E_j > c1 at every step,
    // recomputed here from the centres (not from the flight's own flags).
    for (const auto& p : b.trajectory)
      for (const auto& c : pm.centers) ASSERT_GT((p - c).norm(), pm.c1_m) << file;
    EXPECT_FALSE(b.entered_no_fly) << file;
    // ... and of the L-shaped no-fly block (the scene's prisms): outside every box by more
    // than the body radius, Eigen's exact box distance.
    ASSERT_TRUE(mission.prisms.has_value());
    for (const auto& p : b.trajectory)
      for (const auto& box : mission.prisms->prisms)
        ASSERT_GT(box.exteriorDistance(p), 0.5) << file << " at " << p.transpose();
    // The reactive flight ends within the goal tolerance of the goal.
    ASSERT_FALSE(b.trajectory.empty());
    const auto req = planning::make_request(mission, world);
    EXPECT_LE((b.trajectory.back() - req.goal).head<2>().norm(),
              privacy_baseline_scenario(mission).controller.goal_tolerance_m + 1e-9);

    auto q = req;
    q.planner = "privacy_dp";
    const auto dp = planning::plan(*world.env, q);
    ASSERT_EQ(dp.status, planning::PlanStatus::Found) << file << ": " << dp.reason;
    std::printf(
        "%-24s DP privacy %.3f s (%.1f s)  reactive %.3f s (cruise-timed %.1f s, "
        "flown %.3f s over %.1f s)\n",
        file, dp.metrics.privacy_cost, dp.metrics.flight_time_s, b.privacy_cost_s, b.flight_time_s,
        b.privacy_cost_flown_s, b.flight.time_s);
    // The DP is optimal over lattice paths within its step bound; the reactive flight is
    // not a lattice path, so this is not implied by optimality: it asserts that the
    // continuous reactive trajectory does not find a privacy-cheaper route than the DP's
    // lattice (it could, by passing between regions closer than a lattice spacing allows,
    // or by the DP's step bound cutting off a long detour). Both costs are the same
    // integral, evaluate_path timed at the cruise speed.
    EXPECT_LE(dp.metrics.privacy_cost, b.privacy_cost_s) << file;
  }
}

TEST(PrivacyBaseline, SceneWithoutPrivacyRegionsIsRejected) {
  const auto mission = planning::load_mission_scenario(std::string(HELIO_ASSETS_DIR) +
                                                       "/scenarios/report_energy_urban.json");
  ASSERT_FALSE(mission.request.privacy.has_value());
  try {
    privacy_baseline_scenario(mission);
    FAIL() << "expected a RangeError";
  } catch (const RangeError& e) {
    EXPECT_NE(std::string(e.what()).find("privacy"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace helio::avoidance
