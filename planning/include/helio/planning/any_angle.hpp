// Any-angle post-processing of lattice walks for the energy- and time-optimal planners.
//
// The label searches (energy_planners.hpp) are exact over 26-connected lattice walks; a path
// that flies any angle (smoothed A*, RRT*) can be shorter and so cheaper. This step keeps the
// best subsequence of a walk's nodes such that consecutive kept nodes are in line of sight
// (Lattice::line_of_sight), each straight segment evaluated exactly by the rule of
// evaluate_path (plan.hpp): pieces of at most max_piece_m, trapezoid solar gain at the
// position AND the time the vehicle is there, battery clamp at capacity, E_min after every
// piece. It is a dynamic program over the walk's indices, in the spirit of the any-angle
// shortcutting of Theta* (Nash, Daniel, Koenig & Felner 2007) but exact over subsequences.
//
// Exactness (docs/planning.md, "Any-angle post-processing"): the battery after a segment is a
// monotone non-decreasing function of the battery before it (composition of battery_step),
// and feasibility is monotone too. When the environment does not change over the flight
// (a segment's outcome does not depend on the time it starts), one label per index (the most
// battery) is exact for energy, and a Pareto front of (time, battery) per index is exact for
// time. With time-dependent shadows the labels are heuristic (a later segment's outcome
// depends on the arrival time); every candidate is still evaluated exactly, and the walk
// itself is a candidate, so the result is never worse than the walk.
#pragma once

#include "helio/planning/lattice.hpp"
#include "helio/planning/params.hpp"
#include "helio/planning/planner_registry.hpp"
#include "helio/shadow/environment.hpp"

#include <Eigen/Core>

#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

namespace helio::planning {

/// Where the vehicle is in the energy model: seconds after departure and battery, J.
struct FlightState {
  double time_s = 0;
  double battery_j = 0;
};

/// One straight segment under evaluate_path's rule, from any state (the same arithmetic in
/// the same order, so a chain of segments gives evaluate_path's numbers to the last bit).
class SegmentEvaluator {
 public:
  SegmentEvaluator(const shadow::Environment& env, const VehicleParams& vehicle,
                   shadow::UtcTime departure, double max_piece_m);

  /// Flies a -> b from s (updated in place). False when the battery falls below E_min after
  /// some piece, or (beat_j > -inf) as soon as the battery cannot end above beat_j even with
  /// the largest harvest on the remaining pieces; s is then not meaningful.
  bool fly(const Eigen::Vector3d& a, const Eigen::Vector3d& b, FlightState& s,
           double beat_j = -std::numeric_limits<double>::infinity()) const;

  /// Upper bound on the battery after a -> b from battery b0, J: min(capacity, b0 -
  /// consumption + duration * the largest harvest power). No environment query. +inf harvest
  /// (no bound) for SolarSource::Environment.
  double battery_upper_bound(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double b0) const;
  /// Duration of a -> b, s (the phase model; equal to the evaluated time up to rounding).
  double duration_s(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const;

  /// The state at departure: (0, initial battery); feasible() is false when it is below E_min.
  FlightState departure_state() const { return {0.0, vehicle_.initial_battery_j()}; }
  bool feasible_start() const { return vehicle_.initial_battery_j() >= vehicle_.battery_min_j; }
  const VehicleParams& vehicle() const { return vehicle_; }

  /// Flies a whole polyline from departure_state(); returns false when infeasible.
  bool fly_path(const std::vector<Eigen::Vector3d>& vertices, FlightState& s) const;

 private:
  double power(const Eigen::Vector3d& p, double heading, double time_s) const;

  const shadow::Environment& env_;
  VehicleParams vehicle_;
  shadow::UtcTime departure_;
  double max_piece_m_;
  double max_power_w_;  ///< Largest harvest power (bound), W; +inf when none is known.
};

/// What the dynamic program optimises.
enum class AnyAngleObjective {
  Energy,  ///< Most battery at the goal (feasible paths only).
  Time,    ///< Least arrival time at the goal (feasible paths only), then most battery.
};

/// Work bounds of the dynamic program.
struct AnyAngleOptions {
  /// Longest jump, in walk indices, the DP considers (0: no limit). plan()'s planners use
  /// default_max_jump(n) so that the work stays bounded on long walks.
  std::size_t max_jump = 0;
  /// Time objective: most (time, battery) labels kept per index (Pareto front thinned
  /// evenly beyond it, keeping the fastest and the fullest label). Exact when never reached.
  std::size_t max_time_labels = 32;
};

/// The jump bound plan()'s planners use for a walk of n nodes: no limit up to 1,500 nodes
/// (about 1.1 M index pairs), beyond that a window so that n * window stays about 1.1 M
/// (at least 64 indices).
std::size_t default_max_jump(std::size_t n);

/// A path the DP or the candidate selection chose.
struct AnyAnglePath {
  bool feasible = false;
  std::vector<std::size_t> kept;       ///< Indices into the walk, first and last always kept.
  FlightState end;                     ///< Exact state at the goal (fly_path of the kept nodes).
  std::size_t segments_evaluated = 0;  ///< Exact segment evaluations done.
};

/// The best subsequence of `walk` (first and last node kept) such that consecutive kept
/// nodes are consecutive in the walk (a lattice move) or in line of sight, for `objective`.
/// Only feasible paths count; infeasible when none is.
AnyAnglePath best_line_of_sight_subsequence(const Lattice& lattice,
                                            const std::vector<std::uint32_t>& walk,
                                            const SegmentEvaluator& eval,
                                            AnyAngleObjective objective,
                                            const AnyAngleOptions& options = {});

/// True when (feasible, state) a is strictly better than b for the objective (feasible first;
/// energy: more battery, then less time; time: less time, then more battery).
bool better_for(AnyAngleObjective objective, bool a_feasible, const FlightState& a, bool b_feasible,
                const FlightState& b);

/// Vertex shifting after the DP: up to `rounds` sweeps, each moving every interior vertex to
/// the neighbouring free node (26-neighbourhood) that keeps line of sight to both neighbours
/// and improves the state at the next vertex (energy: more battery; time: no later and no less
/// battery), then the DP again over the shifted sequence. It lets corners move towards the
/// obstacles they turn around, off the walk. A local search: it never makes a path worse in a
/// time-invariant environment, and candidates are compared by exact evaluation anyway.
std::vector<std::uint32_t> shift_vertices(const Lattice& lattice, std::vector<std::uint32_t> nodes,
                                          const SegmentEvaluator& eval, AnyAngleObjective objective,
                                          int rounds);

/// The candidate paths of the planners, for every non-empty walk in order: the DP's
/// subsequence for energy shifted and unshifted, the same for time, the greedy smoothing
/// (smooth_path, astar.hpp) and the walk itself.
std::vector<std::vector<std::uint32_t>> any_angle_candidates(
    const Lattice& lattice, const std::vector<std::vector<std::uint32_t>>& walks,
    const SegmentEvaluator& eval);

/// The best of `candidates` for the objective, each evaluated exactly from departure (a later
/// one wins only when better by more than rounding: 1e-12 x capacity, 1e-9 s). Infeasible
/// (and the first candidate) when none is feasible.
struct AnyAngleChoice {
  bool feasible = false;
  std::vector<std::uint32_t> nodes;
  FlightState end;
};
AnyAngleChoice choose_any_angle(const Lattice& lattice,
                                const std::vector<std::vector<std::uint32_t>>& candidates,
                                const SegmentEvaluator& eval, AnyAngleObjective objective);

/// Lazy Theta* (Nash, Koenig & Tovey 2010) from s to g on the lattice with the phase model's
/// flight time (segment_cost) as the cost: an any-angle path whose consecutive vertices are in
/// line of sight, another candidate walk for the planners (it can find a route that is longer
/// on the lattice but shorter at any angle). Empty when g is not reached.
std::vector<std::uint32_t> lazy_theta_star(const Lattice& lattice, const VehicleParams& vehicle,
                                           std::uint32_t s, std::uint32_t g);

/// The piece length plan() evaluates every path with: one lattice edge, sqrt(3) x resolution,
/// plus rounding slack (plan.cpp; AnyAngle.PlanReportsTheNumbersTheDpComputed checks that
/// plan()'s metrics equal the DP's to the last bit).
double evaluation_piece_m(double resolution_m);

/// The planners' step (run_energy_optimal / run_time_optimal in planner_registry.cpp): given
/// the label search's output for the planner's objective (`own`) and for the other objective
/// (`other`, used when Found), the best for `objective` of any_angle_candidates over the two
/// walks and the A* shortest walk. Both planners choose from the same candidates, so
/// energy_optimal never has less battery than time_optimal and time_optimal is never slower.
/// When no label search found a feasible walk (InfeasibleEnergy), a feasible candidate still
/// makes it Found. Other statuses of `own` pass through.
PlannerOutput any_angle_refine(const PlannerInput& in, PlannerOutput own,
                               const PlannerOutput& other, AnyAngleObjective objective);

}  // namespace helio::planning
