#include "helio/planning/any_angle.hpp"

#include "helio/planning/astar.hpp"
#include "helio/planning/energy.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <queue>

namespace helio::planning {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr std::size_t kNoIndex = std::numeric_limits<std::size_t>::max();
// Full DP (every index pair) up to this many walk nodes; beyond, a window keeping the pairs
// about kFullDpNodes^2 / 2.
constexpr std::size_t kFullDpNodes = 1500;
constexpr std::size_t kMinWindow = 64;
// Pruning tolerances: a pair is skipped when its bound beats the best label by less than
// this (relative to the capacity for batteries, absolute seconds for times): far below any
// difference the model can resolve, and it keeps rounding noise from re-evaluating collinear
// alternatives of equal cost.
constexpr double kBatteryTolRel = 1e-12;
constexpr double kTimeTolS = 1e-9;
// Sweeps of vertex shifting (each moves a vertex by at most one node).
constexpr int kShiftRounds = 8;

std::vector<Eigen::Vector3d> positions_of(const Lattice& lat,
                                          const std::vector<std::uint32_t>& nodes) {
  std::vector<Eigen::Vector3d> p;
  p.reserve(nodes.size());
  for (auto v : nodes) p.push_back(lat.position(v));
  return p;
}

/// Kept indices from a parent array ending at `last`.
std::vector<std::size_t> chain(const std::vector<std::size_t>& parent, std::size_t last) {
  std::vector<std::size_t> kept;
  for (std::size_t i = last; i != kNoIndex; i = parent[i]) kept.push_back(i);
  std::reverse(kept.begin(), kept.end());
  return kept;
}

/// Energy: one label per index, the most battery (exact for a time-invariant environment:
/// a segment's end battery is monotone non-decreasing in its start battery). Labels are
/// pushed forward in index order, so label i is final when it is expanded.
AnyAnglePath energy_dp(const Lattice& lat, const std::vector<std::uint32_t>& walk,
                       const std::vector<Eigen::Vector3d>& pos, const SegmentEvaluator& eval,
                       std::size_t max_jump) {
  const std::size_t n = walk.size();
  const double emin = eval.vehicle().battery_min_j;
  const double tol = kBatteryTolRel * eval.vehicle().battery_capacity_j;
  std::vector<double> best(n, -kInf);
  std::vector<FlightState> state(n);
  std::vector<std::size_t> parent(n, kNoIndex);
  AnyAnglePath out;
  state[0] = eval.departure_state();
  best[0] = state[0].battery_j;
  for (std::size_t i = 0; i + 1 < n; ++i) {
    if (best[i] == -kInf) continue;
    const std::size_t jmax = max_jump ? std::min(n - 1, i + max_jump) : n - 1;
    for (std::size_t j = i + 1; j <= jmax; ++j) {
      const double ub = eval.battery_upper_bound(pos[i], pos[j], best[i]);
      if (ub < emin - tol || !(ub > best[j] + tol)) continue;
      if (j > i + 1 && !lat.line_of_sight(walk[i], walk[j])) continue;
      FlightState s = state[i];
      ++out.segments_evaluated;
      if (!eval.fly(pos[i], pos[j], s, best[j]) || !(s.battery_j > best[j])) continue;
      best[j] = s.battery_j;
      state[j] = s;
      parent[j] = i;
    }
  }
  if (best[n - 1] == -kInf) return out;
  out.feasible = true;
  out.kept = chain(parent, n - 1);
  out.end = state[n - 1];
  return out;
}

/// A label of the time DP: state, and where it came from (index, label there).
struct TimeLabel {
  FlightState s;
  std::size_t parent_index = kNoIndex;
  std::size_t parent_label = 0;
};

/// True when some label of `front` arrives no later (within kTimeTolS) with no less battery
/// (within tol) than (t, b).
bool dominated(const std::vector<TimeLabel>& front, double t, double b, double tol) {
  for (const auto& m : front)
    if (m.s.time_s <= t + kTimeTolS && m.s.battery_j >= b - tol) return true;
  return false;
}

/// Inserts a non-dominated label into a Pareto front sorted by time, dropping the labels it
/// dominates; beyond `cap` labels, removes the interior label whose neighbours are closest in
/// time (the fastest and the fullest always stay).
void insert_label(std::vector<TimeLabel>& front, const TimeLabel& l, double tol, std::size_t cap) {
  std::erase_if(front, [&](const TimeLabel& m) {
    return l.s.time_s <= m.s.time_s + kTimeTolS && l.s.battery_j >= m.s.battery_j - tol;
  });
  const auto at = std::lower_bound(
      front.begin(), front.end(), l,
      [](const TimeLabel& a, const TimeLabel& b) { return a.s.time_s < b.s.time_s; });
  front.insert(at, l);
  if (front.size() <= std::max<std::size_t>(cap, 2)) return;
  std::size_t drop = 1;
  double gap = kInf;
  for (std::size_t k = 1; k + 1 < front.size(); ++k) {
    const double g = front[k + 1].s.time_s - front[k - 1].s.time_s;
    if (g < gap) gap = g, drop = k;
  }
  front.erase(front.begin() + static_cast<std::ptrdiff_t>(drop));
}

/// Reconstructs the kept indices of label `label` at index `index`.
std::vector<std::size_t> time_chain(const std::vector<std::vector<TimeLabel>>& fronts,
                                    std::size_t index, std::size_t label) {
  std::vector<std::size_t> kept;
  while (index != kNoIndex) {
    kept.push_back(index);
    const TimeLabel& l = fronts[index][label];
    index = l.parent_index;
    label = l.parent_label;
  }
  std::reverse(kept.begin(), kept.end());
  return kept;
}

/// Time: a Pareto front of (time, battery) per index (exact for a time-invariant environment
/// while no front exceeds its cap: a label that arrives no later with no less battery admits
/// every continuation of the other, no later and with no less battery).
AnyAnglePath time_dp(const Lattice& lat, const std::vector<std::uint32_t>& walk,
                     const std::vector<Eigen::Vector3d>& pos, const SegmentEvaluator& eval,
                     const AnyAngleOptions& opt) {
  const std::size_t n = walk.size();
  const double emin = eval.vehicle().battery_min_j;
  const double tol = kBatteryTolRel * eval.vehicle().battery_capacity_j;
  std::vector<std::vector<TimeLabel>> fronts(n);
  fronts[0].push_back(TimeLabel{eval.departure_state()});
  AnyAnglePath out;
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const std::size_t jmax = opt.max_jump ? std::min(n - 1, i + opt.max_jump) : n - 1;
    for (std::size_t j = i + 1; j <= jmax && !fronts[i].empty(); ++j) {
      const double tau = eval.duration_s(pos[i], pos[j]);
      int los = j == i + 1 ? 1 : -1;  // -1: not checked yet
      for (std::size_t li = 0; li < fronts[i].size(); ++li) {
        const FlightState from = fronts[i][li].s;
        const double ub = eval.battery_upper_bound(pos[i], pos[j], from.battery_j);
        if (ub < emin - tol || dominated(fronts[j], from.time_s + tau, ub, tol)) continue;
        if (los < 0) los = lat.line_of_sight(walk[i], walk[j]) ? 1 : 0;
        if (los == 0) break;
        // The most battery among labels at j arriving no later: a label not above it is
        // dominated, so the flight can stop as soon as it cannot end above it.
        double beat = -kInf;
        for (const auto& m : fronts[j])
          if (m.s.time_s <= from.time_s + tau) beat = std::max(beat, m.s.battery_j);
        FlightState s = from;
        ++out.segments_evaluated;
        if (!eval.fly(pos[i], pos[j], s, beat) || dominated(fronts[j], s.time_s, s.battery_j, tol))
          continue;
        insert_label(fronts[j], TimeLabel{s, i, li}, tol, opt.max_time_labels);
      }
    }
  }
  if (fronts[n - 1].empty()) return out;
  out.feasible = true;
  out.kept = time_chain(fronts, n - 1, 0);  // sorted by time: the fastest first
  out.end = fronts[n - 1].front().s;
  return out;
}

/// True when the state at a vertex after a shift is better than before for the objective, so
/// that the rest of the flight is at least as good (time-invariant environment: the rest's
/// outcome is monotone in the battery there and does not depend on the time): energy, more
/// battery; time, no later and no less battery, one of them strictly.
bool local_gain(AnyAngleObjective objective, const FlightState& s, const FlightState& cur,
                double tol) {
  if (objective == AnyAngleObjective::Energy) return s.battery_j > cur.battery_j + tol;
  return s.time_s <= cur.time_s && s.battery_j >= cur.battery_j &&
         (s.time_s < cur.time_s - kTimeTolS || s.battery_j > cur.battery_j + tol);
}

/// One sweep of vertex shifting: each interior vertex moves to the neighbouring free node
/// (26-neighbourhood) that keeps line of sight to both neighbours and most improves the state
/// at the next vertex (local_gain). Returns whether a vertex moved.
bool shift_sweep(const Lattice& lat, std::vector<std::uint32_t>& nodes,
                 const SegmentEvaluator& eval, AnyAngleObjective objective) {
  const double tol = kBatteryTolRel * eval.vehicle().battery_capacity_j;
  FlightState at = eval.departure_state();  // state at nodes[k - 1]
  bool moved = false;
  for (std::size_t k = 1; k + 1 < nodes.size(); ++k) {
    const Eigen::Vector3d prev = lat.position(nodes[k - 1]), next = lat.position(nodes[k + 1]);
    FlightState best = at;
    if (!eval.fly(prev, lat.position(nodes[k]), best) ||
        !eval.fly(lat.position(nodes[k]), next, best))
      return moved;  // the path is not feasible from here on: nothing to compare against
    std::uint32_t chosen = nodes[k];
    const Eigen::Vector3i c = lat.coords(nodes[k]);
    for (const auto& mv : lattice_moves()) {
      const Eigen::Vector3i q = c + Eigen::Vector3i(mv.dx, mv.dy, mv.dz);
      if (!lat.inside(q.x(), q.y(), q.z())) continue;
      const std::uint32_t v = lat.index(q.x(), q.y(), q.z());
      if (!lat.free(v) || !lat.line_of_sight(nodes[k - 1], v) ||
          !lat.line_of_sight(v, nodes[k + 1]))
        continue;
      FlightState s = at;
      if (!eval.fly(prev, lat.position(v), s) || !eval.fly(lat.position(v), next, s)) continue;
      if (local_gain(objective, s, best, tol)) best = s, chosen = v;
    }
    moved = moved || chosen != nodes[k];
    nodes[k] = chosen;
    if (!eval.fly(prev, lat.position(nodes[k]), at)) return moved;
  }
  return moved;
}

}  // namespace

SegmentEvaluator::SegmentEvaluator(const shadow::Environment& env, const VehicleParams& vehicle,
                                   shadow::UtcTime departure, double max_piece_m)
    : env_(env),
      vehicle_(vehicle),
      departure_(departure),
      max_piece_m_(max_piece_m),
      max_power_w_(vehicle.solar_source == SolarSource::Constant ? vehicle.constant_solar_power_w()
                                                                 : kInf) {}

double SegmentEvaluator::power(const Eigen::Vector3d& p, double heading, double time_s) const {
  const shadow::UtcTime when{departure_.unix_s + time_s};
  if (vehicle_.solar_source == SolarSource::Constant)
    return env_.sunlit(p, when) ? vehicle_.constant_solar_power_w() : 0.0;
  return solar_power_at(env_, vehicle_, p, heading, when);
}

// The loop of evaluate_path (plan.cpp) for one segment, operation for operation.
bool SegmentEvaluator::fly(const Eigen::Vector3d& a, const Eigen::Vector3d& b, FlightState& s,
                           double beat_j) const {
  const Eigen::Vector3d d = b - a;
  const double len = d.norm();
  const double dh = std::hypot(d.x(), d.y());
  const auto sc = segment_cost(vehicle_, dh, d.z());
  const double heading = heading_of(d);
  const int n = std::max(1, static_cast<int>(std::ceil(len / max_piece_m_ - 1e-9)));
  const double dt = sc.duration_s / n, de = sc.consumed_j / n;
  const double cap = vehicle_.battery_capacity_j, emin = vehicle_.battery_min_j;
  double t = s.time_s, bat = s.battery_j;
  double p0 = power(a, heading, t);
  for (int k = 1; k <= n; ++k) {
    const Eigen::Vector3d q = a + d * (double(k) / n);
    const double p1 = power(q, heading, t + dt);
    const double gain = 0.5 * dt * (p0 + p1);
    bat = battery_step(bat, de - gain, cap);
    if (bat < emin) return false;
    // Give up once even full sun on the rest cannot end above beat_j (the caller's best).
    if (beat_j > -kInf && bat - (n - k) * (de - dt * max_power_w_) <= beat_j) return false;
    t += dt;
    p0 = p1;
  }
  s.time_s = t;
  s.battery_j = bat;
  return true;
}

double SegmentEvaluator::battery_upper_bound(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                             double b0) const {
  // Each piece's harvest is at most dt * max power and the clamp only lowers the battery, so
  // the end battery is at most min(cap, b0 - consumption + duration * max power).
  const Eigen::Vector3d d = b - a;
  const auto sc = segment_cost(vehicle_, std::hypot(d.x(), d.y()), d.z());
  const double harvest = sc.duration_s > 0 ? sc.duration_s * max_power_w_ : 0.0;
  return std::min(vehicle_.battery_capacity_j, b0 - sc.consumed_j + harvest);
}

double SegmentEvaluator::duration_s(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const {
  const Eigen::Vector3d d = b - a;
  return segment_cost(vehicle_, std::hypot(d.x(), d.y()), d.z()).duration_s;
}

bool SegmentEvaluator::fly_path(const std::vector<Eigen::Vector3d>& vertices,
                                FlightState& s) const {
  s = departure_state();
  if (!feasible_start()) return false;
  for (std::size_t i = 0; i + 1 < vertices.size(); ++i)
    if (!fly(vertices[i], vertices[i + 1], s)) return false;
  return true;
}

std::size_t default_max_jump(std::size_t n) {
  if (n <= kFullDpNodes) return 0;
  return std::max(kMinWindow, kFullDpNodes * kFullDpNodes / (2 * n));
}

double evaluation_piece_m(double resolution_m) {
  return std::sqrt(3.0) * resolution_m * (1 + 1e-9);
}

AnyAnglePath best_line_of_sight_subsequence(const Lattice& lattice,
                                            const std::vector<std::uint32_t>& walk,
                                            const SegmentEvaluator& eval,
                                            AnyAngleObjective objective,
                                            const AnyAngleOptions& options) {
  if (walk.empty() || !eval.feasible_start()) return {};
  const auto pos = positions_of(lattice, walk);
  if (walk.size() == 1) return {true, {0}, eval.departure_state(), 0};
  return objective == AnyAngleObjective::Energy
             ? energy_dp(lattice, walk, pos, eval, options.max_jump)
             : time_dp(lattice, walk, pos, eval, options);
}

bool better_for(AnyAngleObjective objective, bool a_feasible, const FlightState& a, bool b_feasible,
                const FlightState& b) {
  if (a_feasible != b_feasible) return a_feasible;
  if (!a_feasible) return false;
  if (objective == AnyAngleObjective::Energy)
    return a.battery_j != b.battery_j ? a.battery_j > b.battery_j : a.time_s < b.time_s;
  return a.time_s != b.time_s ? a.time_s < b.time_s : a.battery_j > b.battery_j;
}

std::vector<std::uint32_t> shift_vertices(const Lattice& lattice, std::vector<std::uint32_t> nodes,
                                          const SegmentEvaluator& eval, AnyAngleObjective objective,
                                          int rounds) {
  for (int r = 0; r < rounds; ++r) {
    if (!shift_sweep(lattice, nodes, eval, objective)) break;
    // Shifted vertices may let others go: the DP over the new sequence (consecutive vertices
    // are in line of sight) drops them.
    const auto dp = best_line_of_sight_subsequence(lattice, nodes, eval, objective,
                                                   {default_max_jump(nodes.size()), 32});
    if (!dp.feasible) break;
    std::vector<std::uint32_t> kept;
    for (auto i : dp.kept) kept.push_back(nodes[i]);
    nodes = std::move(kept);
  }
  return nodes;
}

std::vector<std::vector<std::uint32_t>> any_angle_candidates(
    const Lattice& lattice, const std::vector<std::vector<std::uint32_t>>& walks,
    const SegmentEvaluator& eval) {
  std::vector<std::vector<std::uint32_t>> out;
  for (const auto& walk : walks) {
    if (walk.empty()) continue;
    for (auto objective : {AnyAngleObjective::Energy, AnyAngleObjective::Time}) {
      AnyAngleOptions opt;
      opt.max_jump = default_max_jump(walk.size());
      const auto dp = best_line_of_sight_subsequence(lattice, walk, eval, objective, opt);
      if (!dp.feasible) continue;
      std::vector<std::uint32_t> nodes;
      for (auto i : dp.kept) nodes.push_back(walk[i]);
      out.push_back(shift_vertices(lattice, nodes, eval, objective, kShiftRounds));
      out.push_back(std::move(nodes));
    }
    out.push_back(smooth_path(lattice, walk));
    out.push_back(walk);
  }
  return out;
}

AnyAngleChoice choose_any_angle(const Lattice& lattice,
                                const std::vector<std::vector<std::uint32_t>>& candidates,
                                const SegmentEvaluator& eval, AnyAngleObjective objective) {
  // A later candidate replaces the chosen one only when better by more than rounding, so that
  // of equally good paths the first (fewest vertices: the shifted DP paths come first) stays.
  const double tol = kBatteryTolRel * eval.vehicle().battery_capacity_j;
  AnyAngleChoice best;
  bool have = false;
  for (const auto& nodes : candidates) {
    if (nodes.empty()) continue;
    FlightState s;
    const bool ok = eval.fly_path(positions_of(lattice, nodes), s);
    if (have) {
      FlightState margin = best.end;  // best.end moved by the tolerance towards "worse"
      margin.battery_j += objective == AnyAngleObjective::Energy ? tol : 0.0;
      margin.time_s -= objective == AnyAngleObjective::Time ? kTimeTolS : 0.0;
      if (!better_for(objective, ok, s, best.feasible, margin)) continue;
    }
    best = AnyAngleChoice{ok, nodes, s};
    have = true;
  }
  return best;
}

std::vector<std::uint32_t> lazy_theta_star(const Lattice& lat, const VehicleParams& vp,
                                           std::uint32_t s, std::uint32_t g) {
  // Lazy Theta* (Nash, Koenig & Tovey 2010): a successor inherits its parent's parent on the
  // assumption of line of sight; the check is made once, when the node is expanded, and on
  // failure the best closed lattice neighbour becomes the parent.
  auto cost = [&](std::uint32_t a, std::uint32_t b) {
    const Eigen::Vector3d d = lat.position(b) - lat.position(a);
    return segment_cost(vp, std::hypot(d.x(), d.y()), d.z()).duration_s;
  };
  std::vector<double> gv(lat.size(), kInf);
  std::vector<std::uint32_t> parent(lat.size(), 0);
  std::vector<std::uint8_t> closed(lat.size(), 0);
  using QE = std::pair<double, std::uint32_t>;
  std::priority_queue<QE, std::vector<QE>, std::greater<>> q;
  gv[s] = 0;
  parent[s] = s;
  q.emplace(cost(s, g), s);
  while (!q.empty()) {
    const std::uint32_t u = q.top().second;
    q.pop();
    if (closed[u]) continue;
    closed[u] = 1;
    if (parent[u] != u && !lat.line_of_sight(parent[u], u)) {
      gv[u] = kInf;  // SetVertex: the best closed neighbour (one exists: u was reached from one)
      for (int m = 0; m < 26; ++m) {
        if (!(lat.move_mask(u) & (1u << m))) continue;
        const auto w = static_cast<std::uint32_t>(std::int64_t(u) + lat.offset(m));
        if (closed[w] && gv[w] + cost(w, u) < gv[u]) gv[u] = gv[w] + cost(w, u), parent[u] = w;
      }
    }
    if (u == g) break;
    std::uint32_t mask = lat.move_mask(u);
    while (mask) {
      const int m = std::countr_zero(mask);
      mask &= mask - 1;
      const auto v = static_cast<std::uint32_t>(std::int64_t(u) + lat.offset(m));
      if (closed[v]) continue;
      const std::uint32_t p = parent[u];
      const double nv = gv[p] + cost(p, v);
      if (!(nv < gv[v])) continue;
      gv[v] = nv;
      parent[v] = p;
      q.emplace(nv + cost(v, g), v);
    }
  }
  if (!closed[g]) return {};
  std::vector<std::uint32_t> path{g};
  while (path.back() != s) path.push_back(parent[path.back()]);
  std::reverse(path.begin(), path.end());
  return path;
}

namespace {

std::vector<std::uint32_t> nodes_of(const Lattice& lat, const PlannerOutput& out) {
  std::vector<std::uint32_t> nodes;
  if (out.status != PlanStatus::Found) return nodes;
  for (const auto& p : out.vertices) nodes.push_back(*lat.nearest_node(p));
  return nodes;
}

}  // namespace

PlannerOutput any_angle_refine(const PlannerInput& in, PlannerOutput own,
                               const PlannerOutput& other, AnyAngleObjective objective) {
  if (own.status != PlanStatus::Found && own.status != PlanStatus::InfeasibleEnergy) return own;
  const Lattice& lat = in.lattice;
  ShortestPathSearch sp(lat);
  const GridPath gp =
      sp.run(in.start, in.goal, QueueKind::Bucket, in.request.limits.max_expansions);
  const std::vector<std::uint32_t> none;
  const std::vector<std::vector<std::uint32_t>> walks = {
      nodes_of(lat, own), nodes_of(lat, other), gp.found ? gp.nodes : none,
      gp.found ? lazy_theta_star(lat, in.request.vehicle, in.start, in.goal) : none};
  const SegmentEvaluator eval(in.env, in.request.vehicle, in.request.departure,
                              evaluation_piece_m(lat.resolution()));
  const AnyAngleChoice choice =
      choose_any_angle(lat, any_angle_candidates(lat, walks, eval), eval, objective);
  if (!choice.feasible) return own;  // the label search's answer (or its reason) stands
  own.status = PlanStatus::Found;
  own.reason.clear();
  own.vertices = positions_of(lat, choice.nodes);
  own.nodes_expanded += other.nodes_expanded + gp.expanded;
  return own;
}

}  // namespace helio::planning
