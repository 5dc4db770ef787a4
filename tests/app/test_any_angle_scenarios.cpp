// The test on the bundled scenarios (docs/planning.md, "Any-angle post-processing"):
// every file of assets/scenarios (the directory is iterated, so a new scenario is covered
// without editing this test) planned as `helio plan SCENARIO --compare` plans it (cli/
// cmd_plan.cpp: app::load_world, make_request, one lattice with the no-fly zones, every planner
// of applicable_planners, RRT* given the time energy_optimal took). Dynamic scenarios (an
// "avoidance" object, for `helio simulate`) are read by the avoidance reader, whose mission is
// what the simulator plans. In each table no feasible path has less net energy than
// energy_optimal's, or a shorter flight time than time_optimal's, by more than 0.5 %, and both
// are feasible whenever some planner's path is. Here, not in the planning suite, because the
// Berlin scenarios open a real city (app::load_world), as the command does.
#include "helio/app/world.hpp"
#include "helio/avoidance/simulator.hpp"
#include "helio/planning/plan.hpp"
#include "helio/planning/scenario.hpp"
#include "support/files.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <functional>
#include <map>
#include <string>

namespace fs = std::filesystem;
using namespace helio::planning;

namespace {

constexpr double kMargin = 0.005;  // the 0.5 %

MissionScenario load_any(const fs::path& file) {
  const auto j = nlohmann::json::parse(helio::test::read_file(file));
  if (j.contains("avoidance")) return helio::avoidance::load_dynamic_scenario(file).mission;
  return load_mission_scenario(file);
}

/// The --compare loop of cli/cmd_plan.cpp on a scenario's world.
std::map<std::string, PlanResult> compare(const ScenarioWorld& world, const PlanRequest& req) {
  std::function<bool(const Eigen::Vector3d&)> no_fly;
  if (req.privacy) {
    const PrivacyModel pm = *req.privacy;
    no_fly = [pm](const Eigen::Vector3d& p) { return pm.no_fly(p); };
  }
  const Lattice lattice(*world.env, lattice_spec_for(req), no_fly);
  std::map<std::string, PlanResult> by;
  double energy_optimal_s = 0;
  for (const auto& p : applicable_planners(req)) {
    auto q = req;
    q.planner = p;
    if (p == "rrtstar" && energy_optimal_s > 0) q.limits.sampling_time_s = energy_optimal_s;
    by[p] = plan(*world.env, lattice, q);
    if (p == "energy_optimal") energy_optimal_s = by[p].planning_time_ms / 1000.0;
  }
  return by;
}

bool feasible(const PlanResult& r) { return r.status == PlanStatus::Found && r.metrics.feasible; }

void expect_optimal_planners_win(const fs::path& file) {
  const MissionScenario sc = load_any(file);
  const ScenarioWorld world = helio::app::load_world(sc);
  const auto by = compare(world, make_request(sc, world));
  const PlanResult& e = by.at("energy_optimal");
  const PlanResult& t = by.at("time_optimal");
  for (const auto& [name, r] : by) {
    std::printf("  %-16s %-17s time %9.3f s  net %9.2f J  feasible %d\n", name.c_str(),
                to_string(r.status), r.metrics.flight_time_s, r.metrics.net_energy_j,
                int(r.metrics.feasible));
    if (!feasible(r)) continue;
    ASSERT_TRUE(feasible(e)) << file << ": " << name << " is feasible, energy_optimal not";
    ASSERT_TRUE(feasible(t)) << file << ": " << name << " is feasible, time_optimal not";
    EXPECT_GE(r.metrics.net_energy_j, e.metrics.net_energy_j * (1 - kMargin))
        << file << ": " << name << " " << r.metrics.net_energy_j << " J vs energy_optimal "
        << e.metrics.net_energy_j << " J";
    EXPECT_GE(r.metrics.flight_time_s, t.metrics.flight_time_s * (1 - kMargin))
        << file << ": " << name << " " << r.metrics.flight_time_s << " s vs time_optimal "
        << t.metrics.flight_time_s << " s";
  }
}

}  // namespace

TEST(AnyAngleScenarios, EnergyAndTimeOptimalWinEveryBundledCompareTable) {
  int files = 0;
  for (const auto& entry : fs::directory_iterator(HELIO_ASSETS_DIR "/scenarios")) {
    if (entry.path().extension() != ".json") continue;
    ++files;
    SCOPED_TRACE(entry.path().string());
    std::printf("%s\n", entry.path().filename().c_str());
    expect_optimal_planners_win(entry.path());
  }
  EXPECT_GE(files, 6);  // the six scenarios of this commit; more when others are added
}
