// Energy-aware planners on the lattice: most energy left (energy-optimal), minimum time under
// the energy floor (time-optimal, exact resource-constrained shortest path), and the report's
// heuristic "time-efficient" A* with a battery check, for comparison.
//
// Edge model: energy.hpp (phase durations and consumption, trapezoid solar gain at the two
// nodes of an edge, evaluated at the times the vehicle is there, battery clamp at capacity,
// E_min floor). Exactness arguments: docs/planning.md, "Energy-optimal" and "Time-optimal".
#pragma once

#include "helio/planning/lattice.hpp"
#include "helio/planning/params.hpp"
#include "helio/shadow/environment.hpp"

#include <cstdint>
#include <vector>

namespace helio::planning {

/// How the planners treat the time dependence of shadows.
enum class TimeModel {
  /// The sun is frozen at the departure time during the search; labels are per node. Exact
  /// when the environment does not change over the flight (fixed sun, one atlas slot).
  Static,
  /// Shadows are queried at the exact arrival time; labels are per (node, arrival time), the
  /// time being kept exactly as counts of each move duration. Exact for any time dependence
  /// within the horizon; the number of labels grows quickly (small lattices, short flights).
  Exact,
};

/// Settings common to the energy-aware searches.
struct EnergySearchConfig {
  VehicleParams vehicle;
  TimeModel time_model = TimeModel::Static;
  shadow::UtcTime departure;
  /// Longest flight considered, s (<= 0: derived, see derived_horizon_s). Used by TimeModel::
  /// Exact and by the time-optimal planners; Static energy-optimal searches all walks.
  double horizon_s = 0;
  std::size_t max_labels = 50'000'000;  ///< Label limit; reached -> outcome LimitHit.
  double max_planning_time_s = 60;      ///< Wall-clock limit; reached -> outcome LimitHit.
};

/// Outcome of a label search.
enum class SearchOutcome { Found, NoFeasiblePath, LimitHit };

/// A walk on the lattice with the battery the search computed at each node.
struct LabelPath {
  SearchOutcome outcome = SearchOutcome::NoFeasiblePath;
  std::vector<std::uint32_t> nodes;  ///< Start to goal (a walk: nodes may repeat).
  std::vector<double> times_s;       ///< Arrival time at each node, s after departure.
  std::vector<double> battery_j;     ///< Battery at each node, J.
  std::size_t expanded = 0;          ///< Labels expanded.
  std::size_t labels = 0;            ///< Labels created.
};

/// Longest feasible flight, s: with p_min = the least net power any move can draw
/// (consumption minus the largest possible harvest, Constant source), every second of flight
/// costs at least p_min, so no feasible flight lasts longer than (E0 - E_min) / p_min.
/// Returns +inf when p_min <= 0 or the source is Environment (no bound known).
double derived_horizon_s(const VehicleParams& p);

/// Maximum battery at the goal over all feasible walks (battery >= E_min at every node).
/// Static: label-correcting search over nodes with dominance on battery; Exact: dynamic
/// programming over (node, exact arrival time) in order of time, up to the horizon.
LabelPath energy_optimal(const Lattice& lattice, const shadow::Environment& env,
                         std::uint32_t start, std::uint32_t goal, const EnergySearchConfig& c);

/// Minimum arrival time at the goal over feasible walks within the horizon. Static: labels
/// (time, battery) per node with Pareto dominance, A* order on a consistent time heuristic.
/// Exact: labels per (node, exact arrival time), best battery per label.
LabelPath time_optimal(const Lattice& lattice, const shadow::Environment& env, std::uint32_t start,
                       std::uint32_t goal, const EnergySearchConfig& c);

/// The report's "time-efficient" algorithm (report.tex, Algorithm 2): A* on time with one
/// label per node, a closed set, and a battery check when relaxing an edge. Not exact: it can
/// miss feasible paths and return slower ones.
LabelPath time_heuristic(const Lattice& lattice, const shadow::Environment& env,
                         std::uint32_t start, std::uint32_t goal, const EnergySearchConfig& c);

/// Lower bound on the flight time between two nodes, s (consistent: used as A* heuristic).
double time_lower_bound_s(const Lattice& lattice, const VehicleParams& p, std::uint32_t a,
                          std::uint32_t b);

}  // namespace helio::planning
