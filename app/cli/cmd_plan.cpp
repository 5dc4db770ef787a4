// helio plan SCENARIO --out DIR [--planner NAME] [--objective ...] [--compare]
// helio plan --map FILE --start X,Y,Z --goal X,Y,Z [--planner NAME] [--json] [--queries FILE]
//   [--summary-only]
// Plans a mission from a scenario file (docs/scenarios.md) and writes the path and plots, or
// answers quick shortest-path queries on a bundle, an OctoMap .bt or a MovingAI voxel map.
#include "command_registry.hpp"
#include "number_list.hpp"

#include "helio/app/plan_output.hpp"
#include "helio/app/quick_map.hpp"
#include "helio/app/world.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/planning/plan.hpp"
#include "helio/planning/plan_workspace.hpp"
#include "helio/planning/planner_registry.hpp"
#include "helio/planning/scenario.hpp"
#include "helio/shadow/time.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>

namespace helio::cli {
namespace {

using namespace helio::app;
using namespace helio::planning;

Eigen::Vector3d parse_xyz(const std::string& text, const std::string& what) {
  const auto v = parse_number_list(text, what, 3, 3);
  return {v[0], v[1], v[2]};
}

struct Args {
  std::string scenario, planner, objective, out, map, start, goal, queries, departure;
  bool compare = false, json = false, summary_only = false;
  double resolution = 0, clearance = 0;
};

std::function<bool(const Eigen::Vector3d&)> no_fly(const PlanRequest& r) {
  if (!r.privacy) return {};
  const PrivacyModel pm = *r.privacy;
  return [pm](const Eigen::Vector3d& p) { return pm.no_fly(p); };
}

void check_planner(const std::string& name) {
  if (!name.empty() && !find_planner(name))
    throw RangeError("--planner: unknown planner '" + name + "' (known: " + planner_names() + ")");
}

/// The --planner help: one line per registered planner.
std::string planner_help() {
  std::string text = "Planner (default: the objective's):";
  for (const auto& p : planner_registry()) {
    text += "\n  " + std::string(p.name) + " (" + to_string(p.objectives.front()) +
            (p.is_default ? ", default" : "") + "): " + std::string(p.description);
  }
  return text;
}

int run_scenario(const Args& a) {
  if (a.out.empty()) throw RangeError("helio plan: --out DIR is required with a scenario");
  auto sc = load_mission_scenario(a.scenario);
  if (!a.objective.empty()) {
    sc.request.objective = parse_objective(a.objective, "--objective");
    if (a.planner.empty()) sc.request.planner.clear();  // the objective's default planner
  }
  check_planner(a.planner);
  if (!a.planner.empty()) sc.request.planner = a.planner;
  const auto world = load_world(sc);
  const PlanRequest req = make_request(sc, world);
  const std::string name = sc.name.empty() ? a.scenario : sc.name;
  std::cout << "scenario " << name << ": " << world.note << "\n";
  std::vector<std::string> planners;
  if (a.compare) planners = applicable_planners(req);
  PlanResult chosen;
  if (a.compare) {
    const Lattice lattice(*world.env, lattice_spec_for(req), no_fly(req));
    std::vector<PlanResult> results;
    double energy_optimal_s = 0;
    for (const auto& p : planners) {
      auto q = req;
      q.planner = p;
      // The comparison: RRT* gets the time our exact energy-optimal planner took.
      if (p == "rrtstar" && energy_optimal_s > 0) q.limits.sampling_time_s = energy_optimal_s;
      results.push_back(plan(*world.env, lattice, q));
      if (p == "energy_optimal") energy_optimal_s = results.back().planning_time_ms / 1000.0;
      std::cerr << "  " << p << ": " << to_string(results.back().status) << " in "
                << results.back().planning_time_ms << " ms\n";
    }
    std::cout << compare_table(results);
    write_compare_files(a.out, plot_world(world, results), req, results, name);
    // The scenario's own planner (or the objective's default) gives the per-path files.
    const std::string own =
        req.planner.empty() ? std::string(default_planner(req.objective).name) : req.planner;
    const auto it = std::find_if(results.begin(), results.end(),
                                 [&](const PlanResult& x) { return x.planner == own; });
    chosen = it != results.end() ? *it : plan(*world.env, lattice, req);
  } else {
    chosen = plan(*world.env, req);
  }
  write_plan_files(a.out, plot_world(world, {chosen}), req, chosen, name);
  std::cout << chosen.planner << ": " << to_string(chosen.status) << " (" << chosen.reason << ")";
  if (chosen.status == PlanStatus::Found)
    std::cout << "; time " << chosen.metrics.flight_time_s << " s, length "
              << chosen.metrics.path_length_m << " m, net energy " << chosen.metrics.net_energy_j
              << " J, battery min " << chosen.metrics.battery_min_j << " J, feasible "
              << (chosen.metrics.feasible ? "yes" : "no") << "; planning "
              << chosen.planning_time_ms << " ms";
  std::cout << "\nwrote " << a.out << "\n";
  return chosen.status == PlanStatus::Found ? 0 : 1;
}

/// The (start, goal) pairs of --queries FILE, or of --start/--goal. All read before any output.
std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> read_queries(const Args& a) {
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> queries;
  if (!a.queries.empty()) {
    std::ifstream in(a.queries);
    if (!in) throw InputError(a.queries + ": cannot open file");
    std::string line;
    std::size_t n = 0;
    while (std::getline(in, line)) {
      ++n;
      if (line.find_first_not_of(" \t\r") == std::string::npos || line[0] == '#') continue;
      std::istringstream ls(line);
      double v[6];
      for (double& x : v)
        if (!(ls >> x))
          throw InputError(a.queries + ":" + std::to_string(n) + ": expected 'sx sy sz gx gy gz'");
      queries.emplace_back(Eigen::Vector3d(v[0], v[1], v[2]), Eigen::Vector3d(v[3], v[4], v[5]));
    }
  } else {
    if (a.start.empty() || a.goal.empty())
      throw RangeError("helio plan --map: give --start and --goal, or --queries FILE");
    queries.emplace_back(parse_xyz(a.start, "--start"), parse_xyz(a.goal, "--goal"));
  }
  return queries;
}

int run_quick(const Args& a) {
  std::optional<shadow::UtcTime> dep;
  if (!a.departure.empty()) dep = shadow::parse_iso8601(a.departure);
  const QuickMap qm = load_quick_map(a.map, dep);
  check_planner(a.planner);
  PlanRequest base;
  base.objective =
      a.objective.empty() ? Objective::Length : parse_objective(a.objective, "--objective");
  base.planner = a.planner;
  if (dep) base.departure = *dep;
  base.resolution_m = a.resolution > 0 ? a.resolution : qm.resolution_m;
  base.clearance_m = a.clearance;
  const auto b = qm.env->bounds();
  // Layers at cell centres from the bottom cell to the top cell.
  base.vehicle.z_min_m = b.min().z() + base.resolution_m / 2;
  base.vehicle.z_max_m = b.max().z() - base.resolution_m / 2;
  base.vehicle.validate("--map " + a.map);
  const Lattice lattice(*qm.env, lattice_spec_for(base));
  auto to_local = [&](const Eigen::Vector3d& p) {
    return qm.cell_coordinates ? Eigen::Vector3d(p.array() + 0.5) : p;
  };
  const auto queries = read_queries(a);
  // One search state for the whole batch: each query then costs the nodes it touches.
  PlanWorkspace workspace;
  bool all_found = true;
  for (std::size_t i = 0; i < queries.size(); ++i) {
    auto q = base;
    q.start = to_local(queries[i].first);
    q.goal = to_local(queries[i].second);
    const auto r = plan(*qm.env, lattice, q, workspace);
    all_found = all_found && r.status == PlanStatus::Found;
    if (a.json || !a.queries.empty() || a.summary_only) {
      nlohmann::json j = r;
      if (a.summary_only) j.erase("path");
      j["query"] = i;
      j["map"] = qm.kind;
      std::cout << j.dump() << "\n";
    } else {
      std::cout << r.planner << ": " << to_string(r.status) << " (" << r.reason << ")";
      if (r.status == PlanStatus::Found)
        std::cout << "; length " << r.metrics.path_length_m << " m, time "
                  << r.metrics.flight_time_s << " s, " << r.nodes_expanded << " nodes expanded, "
                  << r.planning_time_ms << " ms";
      std::cout << "\n";
    }
  }
  return all_found ? 0 : 1;
}

const RegisterCommand kPlan([](CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "plan", "Plan a mission from a scenario file, or quick queries on a map (--map)");
  auto a = std::make_shared<Args>();
  cmd->add_option("scenario", a->scenario, "Scenario JSON file (docs/scenarios.md)");
  cmd->add_option("--planner", a->planner, planner_help());
  cmd->add_option("--objective", a->objective, "Objective: energy, time, distance or privacy")
      ->check(CLI::IsMember({"energy", "time", "distance", "privacy"}));
  cmd->add_option("--out", a->out, "Output directory (created): path, summary and plots");
  cmd->add_flag("--compare", a->compare,
                "Run every applicable planner; print a table, write compare.json/compare.svg");
  cmd->add_option("--map", a->map,
                  "Quick form: bundle directory, OctoMap .bt or MovingAI voxel file");
  cmd->add_option("--start", a->start, "Quick form: start X,Y,Z (metres; cells for MovingAI)");
  cmd->add_option("--goal", a->goal, "Quick form: goal X,Y,Z (metres; cells for MovingAI)");
  cmd->add_option("--queries", a->queries,
                  "Quick form: file of 'sx sy sz gx gy gz' lines; one JSON line per query");
  cmd->add_flag("--json", a->json, "Quick form: print the result as one JSON line");
  cmd->add_flag("--summary-only", a->summary_only,
                "Quick form: JSON lines without the \"path\" array (summary only), for benchmarks");
  cmd->add_option("--resolution", a->resolution,
                  "Quick form: lattice spacing, metres (default: the map's cell size)");
  cmd->add_option("--clearance", a->clearance, "Quick form: required clearance, metres")
      ->capture_default_str();
  cmd->add_option("--departure", a->departure,
                  "Quick form: departure time, ISO 8601 with offset (default: sun at zenith)");
  return [a]() {
    if (!a->map.empty()) {
      if (!a->scenario.empty()) throw RangeError("helio plan: give a scenario or --map, not both");
      return run_quick(*a);
    }
    if (a->scenario.empty()) throw RangeError("helio plan: give a SCENARIO file or --map FILE");
    return run_scenario(*a);
  };
});

}  // namespace
}  // namespace helio::cli
