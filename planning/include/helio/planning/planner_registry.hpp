// The one list of planners. plan() dispatches through it, scenario files and `helio plan
// --planner` are checked against it, `helio plan --help` and docs/planning.md list it (a test
// checks that every planner here is named in docs/planning.md).
#pragma once

#include "helio/planning/lattice.hpp"
#include "helio/planning/plan.hpp"
#include "helio/planning/plan_workspace.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace helio::planning {

/// What a planner's entry point gets. start/goal are the snapped lattice nodes, free (plan()
/// has checked them); continuous planners use request.start/goal instead.
struct PlannerInput {
  const shadow::Environment& env;
  const Lattice& lattice;
  const PlanRequest& request;
  std::uint32_t start, goal;
  PlanWorkspace* workspace = nullptr;  ///< Reused search state (plan_workspace.hpp), or null.
};

/// What an entry point returns: a status with its reason, the vertices when Found.
struct PlannerOutput {
  PlanStatus status = PlanStatus::NoPath;
  std::string reason;
  std::vector<Eigen::Vector3d> vertices;
  std::size_t nodes_expanded = 0;
};

struct PlannerInfo {
  std::string_view name;
  std::vector<Objective> objectives;  ///< Objectives it serves (it optimises the first).
  bool is_default = false;            ///< The default planner of objectives.front().
  bool on_lattice = true;             ///< Plans on lattice nodes (else in continuous space).
  bool needs_privacy = false;         ///< Needs PlanRequest::privacy.
  bool compared = true;               ///< Run by `helio plan --compare` (applicable_planners).
  std::string_view description;       ///< One line.
  PlannerOutput (*run)(const PlannerInput&) = nullptr;
};

/// Every planner, in the order `--compare` runs them.
const std::vector<PlannerInfo>& planner_registry();
/// The planner called `name`, or null.
const PlannerInfo* find_planner(std::string_view name);
/// The default planner of an objective.
const PlannerInfo& default_planner(Objective objective);
/// "astar, astar_heap, ..." (registry order), for messages and help texts.
std::string planner_names();
/// The planner named `name` (or the objective's default when empty). Throws RangeError naming
/// `where` and listing the registry when unknown, or when it needs a privacy model and
/// `has_privacy` is false.
const PlannerInfo& resolve_planner(std::string_view name, Objective objective, bool has_privacy,
                                   const std::string& where);

}  // namespace helio::planning
