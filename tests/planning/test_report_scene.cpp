// The report's energy-aware urban scene (assets/scenarios/report_energy_urban.json): the
// ordering of Table 2 must hold for our planners (values in docs/planning.md).
#include "helio/planning/plan.hpp"
#include "helio/planning/prism_scene.hpp"

#include <gtest/gtest.h>

#include <cstdio>

using namespace helio::planning;

TEST(ReportScene, EnergyUrbanOrdering) {
  const auto sc =
      load_scenario(std::string(HELIO_ASSETS_DIR) + "/scenarios/report_energy_urban.json");
  const PrismScene env(sc.scene);
  PlanRequest r;
  r.start = sc.start;
  r.goal = sc.goal;
  r.departure = {sc.departure_unix_s};
  r.vehicle = sc.vehicle;
  r.resolution_m = sc.resolution_m;
  const Lattice lat(env, lattice_spec_for(r));
  auto run = [&](const char* name) {
    auto q = r;
    q.planner = name;
    auto res = plan(env, lat, q);
    std::printf(
        "%-16s %-10s t=%7.2f s  net=%7.1f J  used=%7.1f J  gain=%6.1f J  bmin=%6.1f J  "
        "shadow=%5.1f s  L=%6.1f m  exp=%zu  %.1f ms\n",
        name, to_string(res.status), res.metrics.flight_time_s, res.metrics.net_energy_j,
        res.metrics.energy_used_j, res.metrics.solar_gained_j, res.metrics.battery_min_j,
        res.metrics.time_in_shadow_s, res.metrics.path_length_m, res.nodes_expanded,
        res.planning_time_ms);
    return res;
  };
  const auto e = run("energy_optimal");
  const auto t = run("time_optimal");
  const auto h = run("time_heuristic");
  const auto a = run("smoothed_astar");
  ASSERT_EQ(e.status, PlanStatus::Found);
  ASSERT_EQ(t.status, PlanStatus::Found);
  ASSERT_EQ(a.status, PlanStatus::Found);
  // Energy-optimal arrives with the most battery (= least net energy when nothing clamps).
  EXPECT_GE(e.metrics.battery_final_j, t.metrics.battery_final_j - 1e-9);
  EXPECT_GE(e.metrics.battery_final_j, a.metrics.battery_final_j - 1e-9);
  EXPECT_TRUE(e.metrics.feasible);
  // Exact time-optimal respects E_min and is at least as fast as the heuristic.
  EXPECT_TRUE(t.metrics.feasible);
  EXPECT_GE(t.metrics.battery_min_j, sc.vehicle.battery_min_j - 1e-9);
  if (h.status == PlanStatus::Found) {
    EXPECT_LE(t.metrics.flight_time_s, h.metrics.flight_time_s + 1e-9);
  }
  EXPECT_LE(t.metrics.flight_time_s, e.metrics.flight_time_s + 1e-9);
  // Smoothed A* is the fastest but breaks the energy floor.
  EXPECT_LE(a.metrics.flight_time_s, t.metrics.flight_time_s + 1e-9);
  EXPECT_FALSE(a.metrics.feasible);
}

TEST(ReportScene, PrivacyScenesDpBeatsBaselines) {
  for (const char* file : {"report_privacy_2d.json", "report_privacy_3d.json"}) {
    const auto sc = load_scenario(std::string(HELIO_ASSETS_DIR) + "/scenarios/" + file);
    ASSERT_TRUE(sc.privacy.has_value());
    const PrismScene env(sc.scene);
    PlanRequest r;
    r.start = sc.start;
    r.goal = sc.goal;
    r.vehicle = sc.vehicle;
    r.resolution_m = sc.resolution_m;
    r.privacy = sc.privacy;
    r.limits.sampling_time_s = 0.2;
    double dp_cost = 0;
    for (const char* name : {"privacy_dp", "astar", "smoothed_astar", "rrt"}) {
      auto q = r;
      q.planner = name;
      const auto res = plan(env, q);
      ASSERT_EQ(res.status, PlanStatus::Found) << file << " " << name << ": " << res.reason;
      std::printf("%-24s %-15s privacy=%8.2f s  t=%6.2f s  L=%7.1f m\n", file, name,
                  res.metrics.privacy_cost, res.metrics.flight_time_s, res.metrics.path_length_m);
      for (const auto& w : res.path) ASSERT_FALSE(sc.privacy->no_fly(w.position));
      if (std::string(name) == "privacy_dp") dp_cost = res.metrics.privacy_cost;
      // The DP minimises the privacy cost over lattice paths; A* paths are lattice paths.
      if (std::string(name) == "astar") {
        EXPECT_LE(dp_cost, res.metrics.privacy_cost + 1e-9);
      }
    }
  }
}
