// PlanRequest / PlanResult: statuses with reasons, JSON, prism scene, OMPL baselines,
// privacy model and DP.
#include "helio/mapping/errors.hpp"
#include "helio/planning/astar.hpp"
#include "helio/planning/plan.hpp"
#include "helio/planning/prism_scene.hpp"
#include "helio/planning/privacy.hpp"
#include "planning/dijkstra.hpp"
#include "planning/grid_env.hpp"
#include "planning/wall_scene.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <queue>
#include <random>

using namespace helio::planning;

namespace {

using helio::planning::test::wall_scene;

PlanRequest basic_request() {
  PlanRequest r;
  r.start = Eigen::Vector3d(10, 30, 20);
  r.goal = Eigen::Vector3d(90, 30, 20);
  r.vehicle.z_min_m = 10;
  r.vehicle.z_max_m = 50;
  r.resolution_m = 5;
  return r;
}

}  // namespace

TEST(PrismScene, ExactShadowAndOccupancy) {
  PrismSceneConfig c;
  c.bounds = Eigen::AlignedBox3d(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(100, 100, 100));
  c.prisms.emplace_back(Eigen::Vector3d(40, 40, 0), Eigen::Vector3d(60, 60, 50));
  c.sun_point = Eigen::Vector3d(50, 1000, 1050);  // 45 degrees towards +y seen from (50,50,50)
  const PrismScene s(c);
  EXPECT_TRUE(s.occupied({50, 50, 10}));
  EXPECT_TRUE(s.occupied({50, 50, -1}));   // below ground
  EXPECT_TRUE(s.occupied({150, 50, 10}));  // outside
  EXPECT_FALSE(s.occupied({50, 70, 10}));
  // The three states behind occupied(): the prism and the ground under the bounds' footprint
  // are occupied, air free, beside or above the bounds unknown.
  using helio::shadow::Occupancy;
  EXPECT_EQ(s.occupancy({50, 50, 10}), Occupancy::occupied);
  EXPECT_EQ(s.occupancy({50, 50, -1}), Occupancy::occupied);
  EXPECT_EQ(s.occupancy({50, 70, 10}), Occupancy::free);
  EXPECT_EQ(s.occupancy({150, 50, 10}), Occupancy::unknown);
  EXPECT_EQ(s.occupancy({50, 50, 101}), Occupancy::unknown);
  EXPECT_EQ(s.occupancy({150, 50, -1}), Occupancy::unknown);  // below ground, not under the map
  EXPECT_NEAR(s.clearance({50, 70, 10}), 10.0, 1e-12);  // 10 m from the y = 60 face; ground 10
  // (50, 30, 10): segment to the sun point goes up towards +y through the box: shadow.
  EXPECT_FALSE(s.sunlit({50, 30, 10}, {}));
  // Above the roof, or on the sunny side: lit.
  EXPECT_TRUE(s.sunlit({50, 30, 70}, {}));
  EXPECT_TRUE(s.sunlit({50, 70, 10}, {}));
  // Shadow tip on the line x = 50, z = 10: the ray to the sun, direction (0, 1000 - y, 1040),
  // reaches the front face y = 40 at height 10 + 1040 (40 - y) / (1000 - y); it is blocked
  // iff that height <= 50, i.e. iff 41600 - 1040 y <= 40000 - 40 y, i.e. y >= 1.6.
  EXPECT_TRUE(s.sunlit({50, 1.5, 10}, {}));
  EXPECT_FALSE(s.sunlit({50, 1.7, 10}, {}));
  // Power: sin(elevation) at a level panel.
  helio::shadow::Pose pose;
  pose.position = Eigen::Vector3d(50, 70, 10);
  const Eigen::Vector3d d = (Eigen::Vector3d(50, 1000, 1050) - pose.position).normalized();
  EXPECT_NEAR(s.solar_power(pose, {}), 0.2 * 0.3 * 380 * d.z(), 1e-9);
}

TEST(Plan, StatusValues) {
  const PrismScene open(wall_scene(true)), closed(wall_scene(false));
  auto r = basic_request();
  r.planner = "astar";
  auto res = plan(open, r);
  EXPECT_EQ(res.status, PlanStatus::Found) << res.reason;
  EXPECT_FALSE(res.path.empty());

  res = plan(closed, r);
  EXPECT_EQ(res.status, PlanStatus::NoPath);
  EXPECT_FALSE(res.reason.empty());

  for (const std::string name : {"energy_optimal", "time_optimal", "time_heuristic"}) {
    r.planner = name;
    res = plan(closed, r);
    EXPECT_EQ(res.status, PlanStatus::NoPath) << name;
    res = plan(open, r);
    EXPECT_EQ(res.status, PlanStatus::Found) << name << ": " << res.reason;
    EXPECT_TRUE(res.metrics.feasible);
    // Too little battery for the ~ 80 m trip: 670 J... use 60 J with floor 50 J.
    auto weak = r;
    weak.vehicle.battery_initial_j = 60;
    res = plan(open, weak);
    EXPECT_EQ(res.status, PlanStatus::InfeasibleEnergy) << name << ": " << res.reason;
  }

  r.planner = "energy_optimal";
  auto bad = r;
  bad.start = Eigen::Vector3d(50, 10, 20);  // inside the wall
  EXPECT_EQ(plan(open, bad).status, PlanStatus::StartOccupied);
  bad = r;
  bad.goal = Eigen::Vector3d(500, 10, 20);  // outside the map
  EXPECT_EQ(plan(open, bad).status, PlanStatus::GoalOccupied);
  bad = r;
  bad.planner = "time_optimal";
  bad.limits.max_labels = 3;
  EXPECT_EQ(plan(open, bad).status, PlanStatus::TimeOut);
  bad.planner = "warp_drive";
  EXPECT_THROW(plan(open, bad), helio::RangeError);
  bad = r;
  bad.vehicle.speed_mps = -1;
  EXPECT_THROW(plan(open, bad), helio::RangeError);
}

TEST(Plan, JsonHasAllSummaryFields) {
  const PrismScene open(wall_scene(true));
  auto r = basic_request();
  r.planner = "smoothed_astar";
  const auto res = plan(open, r);
  ASSERT_EQ(res.status, PlanStatus::Found);
  const nlohmann::json j = res;
  EXPECT_EQ(j["status"], "found");
  EXPECT_EQ(j["planner"], "smoothed_astar");
  for (const char* k : {"flight_time_s", "energy_used_j", "solar_gained_j", "battery_min_j",
                        "battery_final_j", "feasible", "time_in_shadow_s", "path_length_m",
                        "privacy_cost", "nodes_expanded", "planning_time_ms"})
    EXPECT_TRUE(j["summary"].contains(k)) << k;
  EXPECT_EQ(j["path"].size(), res.path.size());
  EXPECT_DOUBLE_EQ(j["summary"]["path_length_m"].get<double>(), res.metrics.path_length_m);
  // Smoothed path is no longer than the A* path and shorter than the lattice path here.
  auto r2 = r;
  r2.planner = "astar";
  const auto a = plan(open, r2);
  EXPECT_LE(res.metrics.path_length_m, a.metrics.path_length_m + 1e-9);
}

TEST(Plan, OmplBaselinesProduceValidPaths) {
  const PrismScene open(wall_scene(true));
  for (const std::string name : {"rrt", "rrtstar"}) {
    auto r = basic_request();
    r.planner = name;
    r.limits.sampling_time_s = 0.3;
    const auto res = plan(open, r);
    ASSERT_EQ(res.status, PlanStatus::Found) << name << ": " << res.reason;
    ASSERT_GE(res.path.size(), 2u);
    EXPECT_TRUE((res.path.front().position - r.start).norm() < 1e-9);
    EXPECT_TRUE((res.path.back().position - r.goal).norm() < 1e-6);
    // Every vertex and dense samples of every segment are free (the wall is 10 m thick).
    for (std::size_t i = 0; i + 1 < res.path.size(); ++i)
      for (int k = 0; k <= 50; ++k) {
        const Eigen::Vector3d p =
            res.path[i].position + (res.path[i + 1].position - res.path[i].position) * (k / 50.0);
        ASSERT_FALSE(open.occupied(p)) << name;
      }
    // Through the 20 m gap, at least 80 m long.
    EXPECT_GE(res.metrics.path_length_m, 80.0 - 1e-9);
    EXPECT_GT(res.metrics.energy_used_j, 0);
  }
}

TEST(Privacy, IntensityIsTheReportsLinearDesign) {
  PrivacyModel m;
  m.centers = {Eigen::Vector3d(0, 0, 0)};
  m.c1_m = 10;
  m.c2_m = 30;
  EXPECT_EQ(m.intensity(0, {40, 0, 0}), 0.0);
  EXPECT_EQ(m.intensity(0, {30, 0, 0}), 0.0);
  EXPECT_NEAR(m.intensity(0, {20, 0, 0}), 0.5, 1e-15);  // E/(c1-c2) - c2/(c1-c2) = -1 + 1.5
  EXPECT_NEAR(m.intensity(0, {0, 15, 0}), 0.75, 1e-15);
  EXPECT_EQ(m.intensity(0, {0, 0, 10}), 1.0);
  EXPECT_TRUE(m.no_fly({0, 0, 10}));
  EXPECT_FALSE(m.no_fly({0, 0, 10.01}));
  m.c2_m = 5;
  EXPECT_THROW(m.validate(), helio::RangeError);
}

TEST(Privacy, DynamicProgramMatchesDijkstra) {
  // Non-negative costs: with enough stages the DP optimum equals the minimum-cost path, found
  // here by an independent Dijkstra over the lattice's own moves.
  std::mt19937 rng(8);
  for (int trial = 0; trial < 60; ++trial) {
    const int nz = 1 + trial % 2;
    helio::planning::test::GridEnv env(8, 7, nz, 2.0, 3.0);
    env.randomise(rng, 0.15, 1.0);
    PrivacyModel pm;
    std::uniform_real_distribution<double> ux(0, 16), uy(0, 14);
    for (int j = 0; j < 3; ++j) pm.centers.emplace_back(ux(rng), uy(rng), 3.0);
    pm.c1_m = 1.5;
    pm.c2_m = 6.0;
    LatticeSpec spec;
    spec.resolution_m = 2;
    spec.z_min_m = 3;
    spec.z_max_m = 3 + 2.0 * (nz - 1);
    const Lattice lat(env, spec, [&](const Eigen::Vector3d& p) { return pm.no_fly(p); });
    std::uniform_int_distribution<std::uint32_t> pick(0, lat.size() - 1);
    const auto s = pick(rng), g = pick(rng);
    VehicleParams vp;
    vp.speed_mps = 2;
    vp.climb_rate_mps = 1;
    vp.descent_rate_mps = 1;
    const auto dp = privacy_dp(lat, pm, vp, s, g, lat.size());
    // Dijkstra on edge cost tau/2 (F(u) + F(v)).
    const auto edges = [&](std::size_t node, const auto& relax) {
      const auto u = static_cast<std::uint32_t>(node);
      for (int m = 0; m < 26; ++m) {
        if (!((lat.move_mask(u) >> m) & 1u)) continue;
        const auto& mv = lattice_moves()[m];
        const auto v = static_cast<std::uint32_t>(std::int64_t(u) + lat.offset(m));
        const double tau = 2.0 * std::hypot(mv.dx, mv.dy) / 2.0 + (mv.dz != 0 ? 2.0 / 1.0 : 0.0);
        relax(v, 0.5 * tau * (pm.rate(lat.position(u)) + pm.rate(lat.position(v))));
      }
    };
    const std::vector<double> d = lat.free(s) && lat.free(g)
                                      ? helio::planning::test::dijkstra(lat.size(), s, edges)
                                      : std::vector<double>(lat.size(), INFINITY);
    ASSERT_EQ(dp.found, std::isfinite(d[g])) << trial;
    if (dp.found) {
      ASSERT_NEAR(dp.cost, d[g], 1e-9 * std::max(1.0, d[g])) << trial;
      for (auto n : dp.nodes) ASSERT_FALSE(pm.no_fly(lat.position(n)));
    }
  }
}
