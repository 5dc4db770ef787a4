// The planning library's front door: a PlanRequest in, a PlanResult out.
//
// Planners (PlanRequest::planner): the registry, planner_registry.hpp (energy_optimal,
// time_optimal, time_heuristic, astar, astar_heap, dijkstra, smoothed_astar, rrt, rrtstar,
// privacy_dp; `helio plan --help` and docs/planning.md list them with their objectives).
// Every result's metrics are computed by evaluate_path with the same energy model, so the
// energy of every planner's path is comparable. Expected outcomes (start or goal outside the
// map, outside the altitude band, in a building or a no-fly zone; no path; time-out) are
// PlanStatus values; only misuse (invalid parameters, unknown planner) throws.
#pragma once

#include "helio/planning/energy_planners.hpp"
#include "helio/planning/lattice.hpp"
#include "helio/planning/params.hpp"
#include "helio/planning/privacy.hpp"
#include "helio/shadow/environment.hpp"

#include <Eigen/Core>
#include <nlohmann/json_fwd.hpp>

#include <optional>
#include <string>
#include <vector>

namespace helio::planning {

/// What the planner optimises (chooses the default planner when PlanRequest::planner is "").
enum class Objective { Length, Energy, Time, Privacy };

/// Outcome of a plan() call. Expected outcomes, never exceptions.
enum class PlanStatus {
  Found,             ///< A path was found (see metrics.feasible for the energy floor).
  NoPath,            ///< Start and goal are not connected in free space.
  InfeasibleEnergy,  ///< Connected, but every path breaks the energy floor (or horizon).
  StartOccupied,     ///< Start outside the map, the altitude band or the lattice, in an
                     ///< obstacle or a no-fly zone, or at a blocked lattice node.
  GoalOccupied,      ///< The same for the goal.
  TimeOut,           ///< A planning-time, label or step limit was reached.
};
const char* to_string(PlanStatus s);
const char* to_string(Objective o);

/// Limits of one plan() call.
struct PlanLimits {
  double max_planning_time_s = 60;        ///< Wall clock for the search, s.
  std::size_t max_labels = 50'000'000;    ///< Label limit of the energy-aware searches.
  std::size_t max_expansions = SIZE_MAX;  ///< Node limit of A*.
  double max_flight_time_s = 0;           ///< Horizon, s (<= 0: derived_horizon_s).
  std::size_t max_privacy_steps = 0;      ///< DP stages (0: 4 x Chebyshev hops + 10).
  double sampling_time_s = 1.0;           ///< OMPL planners: solve time, s.
};

/// A planning problem. Positions are local ENU metres; start and goal snap to the nearest
/// lattice node (lattice planners) or are used as given (OMPL planners).
struct PlanRequest {
  Eigen::Vector3d start = Eigen::Vector3d::Zero();
  Eigen::Vector3d goal = Eigen::Vector3d::Zero();
  shadow::UtcTime departure;  ///< Departure time (UTC).
  VehicleParams vehicle;      ///< Energy model and altitude band z_min..z_max.
  double resolution_m = 5.0;  ///< Lattice spacing, m.
  double clearance_m = 0.0;   ///< Required clearance of lattice nodes, m.
  /// Evaluate the lattice's blocks as the search reaches them (LatticeSpec::lazy), so memory
  /// and set-up follow the region explored, not the box (a mission across a city).
  bool lazy_lattice = false;
  Objective objective = Objective::Energy;
  std::string planner;  ///< A registry name; "" = default for objective.
  TimeModel time_model = TimeModel::Static;
  std::optional<PrivacyModel> privacy;  ///< Privacy regions (no-fly cores are obstacles).
  PlanLimits limits;
  unsigned seed = 1;  ///< OMPL random seed (first OMPL call of a process).
};

/// One vertex of a planned path.
struct TimedWaypoint {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< Local ENU, m.
  double time_s = 0;                                   ///< Since departure, s.
  double battery_j = 0;                                ///< Battery on arrival, J (after clamp).
  bool sunlit = false;       ///< env.sunlit at (position, departure + time).
  double solar_power_w = 0;  ///< Harvested power there, W.
};

/// Summary of a path under the energy model (evaluate_path).
struct PathMetrics {
  double flight_time_s = 0;
  double path_length_m = 0;
  double energy_used_j = 0;   ///< Consumption E_out, J.
  double solar_gained_j = 0;  ///< Harvest E_gain before clamping, J.
  double net_energy_j = 0;    ///< energy_used - solar_gained (the report's "Cost (J)").
  double battery_min_j = 0;   ///< Lowest battery over all evaluation points, J.
  double battery_final_j = 0;
  bool feasible = false;        ///< battery >= E_min at every evaluation point.
  double time_in_shadow_s = 0;  ///< Trapezoid integral of (1 - sunlit), s.
  double privacy_cost = 0;      ///< sum_j int F_j dt, s (0 without a privacy model).
};

/// What plan() returns.
struct PlanResult {
  PlanStatus status = PlanStatus::NoPath;
  std::string reason;  ///< Human-readable explanation of the status.
  std::string planner;
  Objective objective = Objective::Energy;
  std::vector<TimedWaypoint> path;
  PathMetrics metrics;
  std::size_t nodes_expanded = 0;
  double planning_time_ms = 0;  ///< Search time (lattice construction excluded), ms.
  double lattice_time_ms = 0;   ///< Lattice construction, ms (0 if a lattice was given).
};

/// nlohmann ADL: a result as {status, reason, planner, objective, path, summary} (positions
/// as [x, y, z]; summary = the metrics + nodes_expanded, planning_time_ms, lattice_time_ms).
void to_json(nlohmann::json& j, const TimedWaypoint& w);
void to_json(nlohmann::json& j, const PathMetrics& m);
void to_json(nlohmann::json& j, const PlanResult& r);

/// The result's JSON plus "scenario" and "departure" (ISO 8601 UTC): the summary.json of
/// `helio plan` and the result of the server's plan method.
nlohmann::json summary_json(const PlanResult& result, const std::string& scenario_name,
                            shadow::UtcTime departure);

/// Evaluates a polyline under the energy model (energy.hpp rule, pieces of at most
/// max_piece_m, times = departure + elapsed). privacy may be null.
PathMetrics evaluate_path(const shadow::Environment& env, const VehicleParams& vehicle,
                          const std::vector<Eigen::Vector3d>& vertices, shadow::UtcTime departure,
                          double max_piece_m, const PrivacyModel* privacy,
                          std::vector<TimedWaypoint>* waypoints = nullptr);

/// Lattice spec a request implies (resolution, clearance, altitude band from the vehicle).
LatticeSpec lattice_spec_for(const PlanRequest& request);

/// Builds the lattice (with no-fly zones when the request has a privacy model) and plans.
/// Throws helio::RangeError for invalid parameters, an unknown planner name, or privacy_dp
/// without privacy regions; every other outcome is a PlanStatus.
PlanResult plan(const shadow::Environment& env, const PlanRequest& request);

/// Plans on a lattice built beforehand (its spec wins over the request's resolution etc.).
PlanResult plan(const shadow::Environment& env, const Lattice& lattice, const PlanRequest& request);

class PlanWorkspace;  // plan_workspace.hpp
/// The same, reusing `workspace`'s search state across calls on the same lattice: a batch of
/// queries then costs the nodes each query touches (`helio plan --map --queries` uses it).
/// Same results as the overload above.
PlanResult plan(const shadow::Environment& env, const Lattice& lattice, const PlanRequest& request,
                PlanWorkspace& workspace);

}  // namespace helio::planning
