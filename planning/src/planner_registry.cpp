// The planner table and each planner's entry point (PlannerInput -> PlannerOutput).
#include "helio/planning/planner_registry.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/planning/any_angle.hpp"
#include "helio/planning/astar.hpp"
#include "helio/planning/energy_planners.hpp"
#include "helio/planning/jps.hpp"
#include "helio/planning/privacy.hpp"
#include "ompl_baselines.hpp"

#include <string>

namespace helio::planning {
namespace {

// The privacy DP keeps one stage array per step; beyond this it would not fit in memory.
constexpr double kMaxPrivacyStageEntries = 2e9;
// Default DP stages: 4 x the Chebyshev hop count plus slack (PlanLimits::max_privacy_steps).
constexpr std::size_t kPrivacyStepsPerHop = 4, kPrivacyExtraSteps = 10;

std::vector<Eigen::Vector3d> positions(const Lattice& lat,
                                       const std::vector<std::uint32_t>& nodes) {
  std::vector<Eigen::Vector3d> v;
  v.reserve(nodes.size());
  for (auto n : nodes) v.push_back(lat.position(n));
  return v;
}

/// A search over the input's lattice: the workspace's when plan() was given one (its arrays
/// are reused), else a fresh one (O(1) to make; its pages are mapped as the search touches them).
GridPath lattice_search(const PlannerInput& in, QueueKind queue, std::size_t max_expansions,
                        double heuristic_weight) {
  if (in.workspace)
    return in.workspace->search(in.lattice)
        .run(in.start, in.goal, queue, max_expansions, heuristic_weight);
  ShortestPathSearch sp(in.lattice);
  return sp.run(in.start, in.goal, queue, max_expansions, heuristic_weight);
}

bool connected(const PlannerInput& in) {
  return lattice_search(in, QueueKind::Bucket, SIZE_MAX, 1.0).found;
}

PlannerOutput found(const Lattice& lat, const std::vector<std::uint32_t>& nodes,
                    std::size_t expanded) {
  return {PlanStatus::Found, "", positions(lat, nodes), expanded};
}

PlannerOutput not_connected(std::size_t expanded) {
  return {PlanStatus::NoPath, "start and goal are not connected", {}, expanded};
}

PlannerOutput shortest(const PlannerInput& in, QueueKind queue, double heuristic_weight,
                       bool smooth) {
  const auto gp = lattice_search(in, queue, in.request.limits.max_expansions, heuristic_weight);
  if (!gp.found)
    return gp.limit_hit
               ? PlannerOutput{PlanStatus::TimeOut, "expansion limit reached", {}, gp.expanded}
               : not_connected(gp.expanded);
  return found(in.lattice, smooth ? smooth_path(in.lattice, gp.nodes) : gp.nodes, gp.expanded);
}

PlannerOutput run_astar(const PlannerInput& in) {
  return shortest(in, QueueKind::Bucket, 1, false);
}
PlannerOutput run_astar_heap(const PlannerInput& in) {
  return shortest(in, QueueKind::BinaryHeap, 1, false);
}
PlannerOutput run_dijkstra(const PlannerInput& in) {
  return shortest(in, QueueKind::Bucket, 0, false);
}
PlannerOutput run_smoothed(const PlannerInput& in) {
  return shortest(in, QueueKind::Bucket, 1, true);
}

// Jump Point Search serves geometric shortest paths only: its pruning is exact for move costs
// equal to move lengths, which the energy, time and privacy objectives (and a moving sun) break.
PlannerOutput run_jps(const PlannerInput& in) {
  const auto& req = in.request;
  if (req.objective != Objective::Length)
    throw RangeError(
        "plan request: planner 'jps' serves the distance objective only (geometric "
        "shortest paths), not '" +
        std::string(to_string(req.objective)) + "'; use astar or the objective's default");
  if (req.privacy)
    throw RangeError(
        "plan request: planner 'jps' does not take privacy regions (geometric "
        "shortest paths only); use astar or privacy_dp");
  if (req.time_model != TimeModel::Static)
    throw RangeError(
        "plan request: planner 'jps' does not take the moving-sun time model "
        "(geometric shortest paths only)");
  JumpPointSearch jps(in.lattice);
  const auto gp = jps.run(in.start, in.goal, req.limits.max_expansions);
  if (!gp.found)
    return gp.limit_hit
               ? PlannerOutput{PlanStatus::TimeOut, "expansion limit reached", {}, gp.expanded}
               : not_connected(gp.expanded);
  return found(in.lattice, gp.nodes, gp.expanded);
}

PlannerOutput sampling(const PlannerInput& in, bool star) {
  const auto& req = in.request;
  const auto o = detail::ompl_plan(in.env, req, star, in.lattice.resolution() / 2);
  if (!o.start_valid)
    return {PlanStatus::StartOccupied, "start lacks the required clearance", {}, 0};
  if (!o.goal_valid) return {PlanStatus::GoalOccupied, "goal lacks the required clearance", {}, 0};
  if (!o.exact)
    return {
        PlanStatus::TimeOut,
        "OMPL found no exact solution within " + std::to_string(req.limits.sampling_time_s) + " s",
        {},
        0};
  return {PlanStatus::Found, "", o.path, 0};
}

PlannerOutput run_rrt(const PlannerInput& in) { return sampling(in, false); }
PlannerOutput run_rrtstar(const PlannerInput& in) { return sampling(in, true); }

EnergySearchConfig energy_config(const PlanRequest& req) {
  EnergySearchConfig c;
  c.vehicle = req.vehicle;
  c.time_model = req.time_model;
  c.departure = req.departure;
  c.horizon_s = req.limits.max_flight_time_s;
  c.max_labels = req.limits.max_labels;
  c.max_planning_time_s = req.limits.max_planning_time_s;
  return c;
}

using LabelSearch = LabelPath (*)(const Lattice&, const shadow::Environment&, std::uint32_t,
                                  std::uint32_t, const EnergySearchConfig&);

PlannerOutput label_search(const PlannerInput& in, LabelSearch search, const char* infeasible) {
  const LabelPath lp = search(in.lattice, in.env, in.start, in.goal, energy_config(in.request));
  if (lp.outcome == SearchOutcome::LimitHit)
    return {PlanStatus::TimeOut, "label or planning-time limit reached", {}, lp.expanded};
  if (lp.outcome == SearchOutcome::NoFeasiblePath)
    return connected(in) ? PlannerOutput{PlanStatus::InfeasibleEnergy, infeasible, {}, lp.expanded}
                         : not_connected(lp.expanded);
  return found(in.lattice, lp.nodes, lp.expanded);
}

constexpr const char* kFloorBroken =
    "every path breaks the energy floor E_min (within the horizon)";

// The lattice optimum, then the best any-angle candidate built from it, the other objective's
// lattice optimum and the shortest walk (any_angle.hpp): never worse than the lattice optimum,
// which is one of the candidates. Both planners choose from the same candidates, so
// energy_optimal never has less battery than time_optimal, nor time_optimal a longer flight.
PlannerOutput run_energy_optimal(const PlannerInput& in) {
  PlannerOutput own = label_search(in, energy_optimal, kFloorBroken);
  if (own.status != PlanStatus::Found && own.status != PlanStatus::InfeasibleEnergy) return own;
  return any_angle_refine(in, std::move(own), label_search(in, time_optimal, kFloorBroken),
                          AnyAngleObjective::Energy);
}
PlannerOutput run_time_optimal(const PlannerInput& in) {
  PlannerOutput own = label_search(in, time_optimal, kFloorBroken);
  if (own.status != PlanStatus::Found && own.status != PlanStatus::InfeasibleEnergy) return own;
  return any_angle_refine(in, std::move(own), label_search(in, energy_optimal, kFloorBroken),
                          AnyAngleObjective::Time);
}
PlannerOutput run_time_heuristic(const PlannerInput& in) {
  return label_search(in, time_heuristic,
                      "the heuristic found no path that keeps the battery >= E_min");
}

PlannerOutput run_privacy_dp(const PlannerInput& in) {
  const auto& lat = in.lattice;
  std::size_t steps = in.request.limits.max_privacy_steps;
  if (steps == 0) {
    const auto hops = (lat.coords(in.start) - lat.coords(in.goal)).cwiseAbs().maxCoeff();
    steps = kPrivacyStepsPerHop * static_cast<std::size_t>(hops) + kPrivacyExtraSteps;
  }
  if (double(steps + 1) * double(lat.size()) > kMaxPrivacyStageEntries)
    return {PlanStatus::TimeOut, "privacy DP would need more than 2 GB of stage memory", {}, 0};
  const auto pp =
      privacy_dp(lat, *in.request.privacy, in.request.vehicle, in.start, in.goal, steps);
  if (pp.found) return found(lat, pp.nodes, pp.expanded);
  if (!connected(in)) return not_connected(pp.expanded);
  return {PlanStatus::TimeOut,
          "goal not reachable within " + std::to_string(steps) + " DP stages",
          {},
          pp.expanded};
}

using O = Objective;

}  // namespace

// One table, longer than 80 lines on purpose: every planner's facts in one place (data, no logic).
const std::vector<PlannerInfo>& planner_registry() {
  static const std::vector<PlannerInfo> registry = {
      {"energy_optimal",
       {O::Energy},
       true,
       true,
       false,
       true,
       "most battery left at the goal: exact over lattice walks (label-correcting search), "
       "then any-angle: line-of-sight subsequences (DP) and vertex shifting of the lattice "
       "optima and the shortest walk",
       run_energy_optimal},
      {"time_optimal",
       {O::Time},
       true,
       true,
       false,
       true,
       "least flight time with battery >= E_min: exact over lattice walks (resource-"
       "constrained search), then the same any-angle candidates as energy_optimal",
       run_time_optimal},
      {"time_heuristic",
       {O::Time},
       false,
       true,
       false,
       true,
       "the report's A* with a battery check (Algorithm 2), not exact",
       run_time_heuristic},
      {"astar",
       {O::Length},
       true,
       true,
       false,
       true,
       "shortest lattice path, A* with the bucket queue and canonical pruning",
       run_astar},
      {"astar_heap",
       {O::Length},
       false,
       true,
       false,
       false,
       "the same A* with a binary heap (baseline)",
       run_astar_heap},
      {"dijkstra",
       {O::Length},
       false,
       true,
       false,
       false,
       "the same search without heuristic (baseline)",
       run_dijkstra},
      {"smoothed_astar",
       {O::Length},
       false,
       true,
       false,
       true,
       "A* then line-of-sight shortcutting (Botea et al. 2004)",
       run_smoothed},
      {"jps",
       {O::Length},
       false,
       true,
       false,
       false,
       "shortest lattice path by Jump Point Search (Harabor & Grastien 2011, in 3D), distance "
       "objective only; the same lengths as astar, faster on open maps, slower in caves",
       run_jps},
      {"rrt",
       {O::Length},
       false,
       false,
       false,
       true,
       "OMPL RRT in continuous space (LaValle 1998)",
       run_rrt},
      {"rrtstar",
       {O::Length},
       false,
       false,
       false,
       true,
       "OMPL RRT* in continuous space (Karaman & Frazzoli 2011)",
       run_rrtstar},
      {"privacy_dp",
       {O::Privacy},
       true,
       true,
       true,
       true,
       "the report's privacy dynamic program (needs privacy regions)",
       run_privacy_dp},
  };
  return registry;
}

const PlannerInfo* find_planner(std::string_view name) {
  for (const auto& p : planner_registry())
    if (p.name == name) return &p;
  return nullptr;
}

const PlannerInfo& default_planner(Objective objective) {
  for (const auto& p : planner_registry())
    if (p.is_default && p.objectives.front() == objective) return p;
  throw std::logic_error(std::string("planner registry: no default planner for objective ") +
                         to_string(objective));
}

std::string planner_names() {
  std::string list;
  for (const auto& p : planner_registry()) list += (list.empty() ? "" : ", ") + std::string(p.name);
  return list;
}

const PlannerInfo& resolve_planner(std::string_view name, Objective objective, bool has_privacy,
                                   const std::string& where) {
  const PlannerInfo* p = name.empty() ? &default_planner(objective) : find_planner(name);
  if (!p)
    throw RangeError(where + ": unknown planner '" + std::string(name) +
                     "' (known: " + planner_names() + ")");
  if (p->needs_privacy && !has_privacy)
    throw RangeError(where + ": planner '" + std::string(p->name) + "' needs privacy regions");
  return *p;
}

}  // namespace helio::planning
