#include "helio/planning/energy_planners.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/planning/energy.hpp"
#include "helio/planning/paged_array.hpp"

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <queue>
#include <unordered_map>

namespace helio::planning {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();

/// Per-move data and the solar power lookup shared by all searches.
class EdgeModel {
 public:
  EdgeModel(const Lattice& lat, const shadow::Environment& env, const EnergySearchConfig& c)
      : lat_(lat), env_(env), p_(c.vehicle), model_(c.time_model), t0_(c.departure) {
    const double r = lat.resolution();
    // Base durations: straight horizontal, diagonal horizontal, one layer up, one layer down.
    const double base[4] = {r / p_.speed_mps, std::sqrt(2.0) * r / p_.speed_mps,
                            r / p_.climb_rate_mps, r / p_.descent_rate_mps};
    // Equal durations share one counter so that equal times get equal keys.
    int cls[4];
    for (int b = 0; b < 4; ++b) {
      cls[b] = -1;
      for (int q = 0; q < nclasses_; ++q)
        if (class_dur_[q] == base[b]) cls[b] = q;
      if (cls[b] < 0) {
        class_dur_[nclasses_] = base[b];
        cls[b] = nclasses_++;
      }
    }
    for (int m = 0; m < 26; ++m) {
      const auto& mv = lattice_moves()[m];
      const double dh = r * std::sqrt(double(mv.dx * mv.dx + mv.dy * mv.dy));
      const auto sc = segment_cost(p_, dh, mv.dz * r);
      // Duration as the sum of class durations, so that key time == summed time.
      std::uint64_t inc = 0;
      double dur = 0;
      const int h = std::abs(mv.dx) + std::abs(mv.dy);
      if (h == 1) {
        inc += 1ull << (16 * cls[0]);
        dur += base[0];
      }
      if (h == 2) {
        inc += 1ull << (16 * cls[1]);
        dur += base[1];
      }
      if (mv.dz > 0) {
        inc += 1ull << (16 * cls[2]);
        dur += base[2];
      }
      if (mv.dz < 0) {
        inc += 1ull << (16 * cls[3]);
        dur += base[3];
      }
      key_inc_[m] = inc;
      tau_[m] = dur;
      consumed_[m] = sc.consumed_j;
      heading_[m] = heading_of(Eigen::Vector3d(mv.dx, mv.dy, mv.dz));
    }
    tau_min_ = *std::min_element(tau_.begin(), tau_.end());
    if (model_ == TimeModel::Static && p_.solar_source == SolarSource::Constant)
      node_power_.emplace(lat.size(), -1.0);
  }

  double tau(int m) const { return tau_[m]; }
  double tau_min() const { return tau_min_; }
  std::uint64_t key_inc(int m) const { return key_inc_[m]; }
  double key_time(std::uint64_t key) const {
    double t = 0;
    for (int q = 0; q < nclasses_; ++q) t += double((key >> (16 * q)) & 0xFFFF) * class_dur_[q];
    return t;
  }
  /// Largest counter value in a key (to guard the 16-bit fields).
  static unsigned max_count(std::uint64_t key) {
    unsigned m = 0;
    for (int q = 0; q < 4; ++q) m = std::max<unsigned>(m, unsigned((key >> (16 * q)) & 0xFFFF));
    return m;
  }

  /// Harvested power at node v, arriving/departing along move m, at t (s after departure).
  double power(std::uint32_t v, int m, double t) {
    if (node_power_) {
      double& cached = (*node_power_)[v];
      if (cached < 0) cached = solar_power_at(env_, p_, lat_.position(v), 0.0, t0_);
      return cached;
    }
    const shadow::UtcTime when{model_ == TimeModel::Static ? t0_.unix_s : t0_.unix_s + t};
    return solar_power_at(env_, p_, lat_.position(v), heading_[m], when);
  }

  /// Net energy cost of move m from u (departing at t) to v: consumption - trapezoid gain.
  double net_cost(std::uint32_t u, std::uint32_t v, int m, double t) {
    const double pu = power(u, m, t);
    const double pv = power(v, m, t + tau_[m]);
    return consumed_[m] - 0.5 * tau_[m] * (pu + pv);
  }

 private:
  const Lattice& lat_;
  const shadow::Environment& env_;
  VehicleParams p_;
  TimeModel model_;
  shadow::UtcTime t0_;
  double class_dur_[4] = {0, 0, 0, 0};
  int nclasses_ = 0;
  std::array<std::uint64_t, 26> key_inc_{};
  std::array<double, 26> tau_{}, consumed_{}, heading_{};
  double tau_min_ = 1;
  std::optional<PagedArray<double>> node_power_;  // -1: not yet computed (pages on touch)
};

struct Label {
  std::uint32_t node;
  std::uint32_t parent;  // label index or kNone
  double battery;
  double time;
  std::uint64_t key;
};

/// The wall-clock limit of one search (EnergySearchConfig::max_planning_time_s), started when
/// the search starts, so that its setup counts too.
class Clock {
 public:
  explicit Clock(double limit_s) : limit_s_(limit_s), t0_(std::chrono::steady_clock::now()) {}
  /// Checked at every expansion: reading the steady clock (tens of ns) is small next to an
  /// expansion's up to 26 solar-power look-ups, and a check sampled every N expansions let
  /// searches shorter than N ignore the limit (a 1 us limit still gave Found).
  bool expired() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count() > limit_s_;
  }

 private:
  double limit_s_;
  std::chrono::steady_clock::time_point t0_;
};

LabelPath reconstruct(const std::vector<Label>& labels, std::uint32_t last) {
  LabelPath out;
  out.outcome = SearchOutcome::Found;
  for (std::uint32_t l = last; l != kNone; l = labels[l].parent) {
    out.nodes.push_back(labels[l].node);
    out.times_s.push_back(labels[l].time);
    out.battery_j.push_back(labels[l].battery);
  }
  std::reverse(out.nodes.begin(), out.nodes.end());
  std::reverse(out.times_s.begin(), out.times_s.end());
  std::reverse(out.battery_j.begin(), out.battery_j.end());
  return out;
}

/// A search that stopped without an answer: `outcome` after `expanded` pops and `labels` labels.
LabelPath stopped(SearchOutcome outcome, std::size_t expanded, std::size_t labels) {
  LabelPath out;
  out.outcome = outcome;
  out.expanded = expanded;
  out.labels = labels;
  return out;
}

/// The result of a finished search: the path to label `last`, or NoFeasiblePath when kNone.
LabelPath finished(const std::vector<Label>& labels, std::uint32_t last, std::size_t expanded) {
  if (last == kNone) return stopped(SearchOutcome::NoFeasiblePath, expanded, labels.size());
  auto path = reconstruct(labels, last);
  path.expanded = expanded;
  path.labels = labels.size();
  return path;
}

double resolved_horizon(const EnergySearchConfig& c) {
  return c.horizon_s > 0 ? c.horizon_s : derived_horizon_s(c.vehicle);
}

struct StateKey {
  std::uint32_t node;
  std::uint64_t key;
  bool operator==(const StateKey&) const = default;
};
struct StateHash {
  std::size_t operator()(const StateKey& s) const {
    std::uint64_t h =
        s.key * 0x9E3779B97F4A7C15ull ^ (std::uint64_t(s.node) * 0xC2B2AE3D27D4EB4Full);
    return static_cast<std::size_t>(h ^ (h >> 29));
  }
};

bool check_start(const Lattice& lat, std::uint32_t s, std::uint32_t g) {
  return s < lat.size() && g < lat.size() && lat.free(s) && lat.free(g);
}

}  // namespace

double derived_horizon_s(const VehicleParams& p) {
  if (p.solar_source != SolarSource::Constant) return kInf;
  const double gain = p.constant_solar_power_w();
  // Net power of each phase is P_phase - gain; a flight's net energy is sum over phases of
  // (P_phase - gain) * phase time >= p_min * total time.
  const double p_min = std::min({p.power_cruise_w, p.power_climb_w, p.power_descent_w}) - gain;
  if (!(p_min > 0)) return kInf;
  return (p.initial_battery_j() - p.battery_min_j) / p_min;
}

double time_lower_bound_s(const Lattice& lat, const VehicleParams& p, std::uint32_t a,
                          std::uint32_t b) {
  const auto ca = lat.coords(a), cb = lat.coords(b);
  const int dx = std::abs(cb.x() - ca.x()), dy = std::abs(cb.y() - ca.y());
  const int dz = cb.z() - ca.z();
  const double oct2 = std::sqrt(2.0) * std::min(dx, dy) + std::abs(dx - dy);
  const double r = lat.resolution();
  return oct2 * r / p.speed_mps + (dz > 0 ? dz * r / p.climb_rate_mps : 0.0) +
         (dz < 0 ? -dz * r / p.descent_rate_mps : 0.0);
}

// ---------------------------------------------------------------------------------------------
// Energy-optimal.

namespace {

/// A* lower bound on the energy still to spend (Hart, Nilsson & Raphael 1968):
/// h(v) = k_h * H(v) + k_z * (z_g - z_v) with H the 2D octile distance to the goal. It is
/// consistent when every move m costs at least k_h * dh_m + k_z * dz_m in full sun (H changes
/// by at most dh_m per move): k_h is the least cost per metre of a level move and k_z a slope
/// that fits every climbing and descending move under that bound. Descents are cheaper than
/// cruise, so one cost per metre for all moves would be a weak bound (it was: the whole Berlin
/// lattice was expanded). When no move can gain, h is clipped at 0 (0 is consistent then).
/// When a move can gain (a descent in the sun harvesting more than it uses) h is not clipped
/// and still consistent, which is all the search needs: its key b - h never increases along a
/// move (min(cap, b - c) - h(v) <= b - c - h(v) <= b - h(u)), so the first pop of a node is
/// final even with gains and the battery's cap. Only when no such line fits (a level move can
/// gain, or the solar power is not the constant one the bound assumes) is h = 0 and the search
/// label-correcting (Dijkstra with re-expansions).
class EnergyBound {
 public:
  EnergyBound(const Lattice& lat, const EdgeModel& em, const VehicleParams& p, std::uint32_t g)
      : lat_(lat), goal_cell_(lat.coords(g)) {
    // Edges can gain energy only if harvest can exceed consumption on some move. least[] is a
    // lower bound on a move's cost only for the constant solar power.
    const bool constant_sun = p.solar_source == SolarSource::Constant;
    gains_possible_ = !constant_sun;
    std::array<double, 26> least{}, move_dh{}, move_dz{};
    for (int m = 0; m < 26; ++m) {
      const auto& mv = lattice_moves()[m];
      move_dh[m] = std::sqrt(double(mv.dx * mv.dx + mv.dy * mv.dy)) * lat.resolution();
      move_dz[m] = mv.dz * lat.resolution();
      least[m] = segment_cost(p, move_dh[m], move_dz[m]).consumed_j -
                 em.tau(m) * p.constant_solar_power_w();
      if (least[m] < 0) gains_possible_ = true;
    }
    for (int m = 0; m < 26; ++m)
      if (move_dz[m] == 0) k_h_ = std::min(k_h_, least[m] / move_dh[m]);
    double z_lo = -kInf, z_hi = kInf;
    for (int m = 0; m < 26; ++m) {
      if (move_dz[m] == 0) continue;
      const double slope = (least[m] - k_h_ * move_dh[m]) / move_dz[m];
      if (move_dz[m] > 0)
        z_hi = std::min(z_hi, slope);
      else
        z_lo = std::max(z_lo, slope);
    }
    if (!constant_sun || !(k_h_ > 0) || z_lo > z_hi)
      k_h_ = 0;  // no usable bound: Dijkstra (label-correcting with gains)
    else
      k_z_ = std::clamp(0.0, z_lo, z_hi);
  }

  /// Whether the first pop of a node is final (no gains, or a consistent bound; see above).
  /// Otherwise the search re-expands a node whenever its battery strictly improves.
  bool label_setting() const { return !gains_possible_ || k_h_ > 0; }

  double operator()(std::uint32_t v) const {
    if (k_h_ == 0) return 0.0;
    const Eigen::Vector3i d = goal_cell_ - lat_.coords(v);
    const int ax = std::abs(d.x()), ay = std::abs(d.y());
    const double octile_2d = std::max(ax, ay) + (std::sqrt(2.0) - 1) * std::min(ax, ay);
    const double bound = lat_.resolution() * (k_h_ * octile_2d + k_z_ * d.z());
    return gains_possible_ ? bound : std::max(0.0, bound);
  }

 private:
  const Lattice& lat_;
  Eigen::Vector3i goal_cell_;
  bool gains_possible_ = false;
  double k_h_ = kInf, k_z_ = 0;
};

/// Static-time energy-optimal search: one best battery per node, max (battery - h) first. With
/// a consistent h (EnergyBound; always when no move gains) this is A* for the monotone edge
/// functions b -> min(cap, b - c): the first pop of the goal is optimal. Otherwise (h = 0 with
/// gains) it is a label-correcting search: a node is re-expanded whenever its battery strictly
/// improves; battery values are bounded by the capacity.
LabelPath energy_optimal_static(const Lattice& lat, const shadow::Environment& env, std::uint32_t s,
                                std::uint32_t g, const EnergySearchConfig& c) {
  const Clock clock(c.max_planning_time_s);
  EdgeModel em(lat, env, c);
  const auto& p = c.vehicle;
  const double cap = p.battery_capacity_j, emin = p.battery_min_j;
  const EnergyBound h(lat, em, p, g);
  PagedArray<double> best(lat.size(), -kInf);  // pages on touch: cost follows the search
  PagedArray<std::uint32_t> best_label(lat.size(), kNone);
  std::vector<Label> labels;
  labels.push_back(Label{s, kNone, p.initial_battery_j(), 0.0, 0});
  best[s] = labels[0].battery;
  best_label[s] = 0;
  std::priority_queue<std::pair<double, std::uint32_t>> q;
  q.emplace(best[s] - h(s), 0);
  std::size_t expanded = 0;
  while (!q.empty()) {
    const std::uint32_t id = q.top().second;
    q.pop();
    const Label L = labels[id];
    if (best_label[L.node] != id) continue;  // superseded
    ++expanded;
    if (L.node == g && h.label_setting()) break;
    if (labels.size() >= c.max_labels || clock.expired())
      return stopped(SearchOutcome::LimitHit, expanded, labels.size());
    std::uint32_t mask = lat.move_mask(L.node);
    while (mask) {
      const int m = std::countr_zero(mask);
      mask &= mask - 1;
      const auto v = static_cast<std::uint32_t>(std::int64_t(L.node) + lat.offset(m));
      const double nb = battery_step(L.battery, em.net_cost(L.node, v, m, L.time), cap);
      if (nb < emin || !(nb > best[v])) continue;
      best[v] = nb;
      best_label[v] = static_cast<std::uint32_t>(labels.size());
      labels.push_back(Label{v, id, nb, L.time + em.tau(m), 0});
      q.emplace(nb - h(v), best_label[v]);
    }
  }
  return finished(labels, best_label[g], expanded);
}

/// The horizon of an exact-time search; throws RangeError when it is infinite or too long
/// for the 16-bit move counters of the time keys.
double exact_horizon(const EnergySearchConfig& c, const EdgeModel& em) {
  const double horizon = resolved_horizon(c);
  if (!std::isfinite(horizon)) {
    throw RangeError(
        "energy planner: TimeModel::Exact needs a finite horizon_s (net power can be <= 0)");
  }
  if (horizon / em.tau_min() > 60000)
    throw RangeError("energy planner: horizon " + std::to_string(horizon) +
                     " s is too long for exact time keys at this resolution");
  return horizon;
}

/// The states (node, time key) of an exact-time search, one label each holding the best
/// battery found so far, and the queue of labels to expand in order of (f, time).
class ExactStates {
 public:
  struct Entry {
    double f, t;
    std::uint32_t id;
    bool operator>(const Entry& o) const { return f != o.f ? f > o.f : t > o.t; }
  };

  /// Offers state (v, key) at time t with battery nb, reached from label `parent`, with f = t +
  /// h. Keeps it when the state is new or nb beats its battery.
  void offer(std::uint32_t v, std::uint64_t key, double t, double nb, std::uint32_t parent,
             double h) {
    auto [it, fresh] = index_.try_emplace(StateKey{v, key}, std::uint32_t(labels_.size()));
    if (!fresh) {
      Label& old = labels_[it->second];
      if (!(nb > old.battery)) return;
      if (!popped_[it->second]) {
        // Not popped yet (the usual case: predecessors come earlier in (f, t) order).
        old.battery = nb;
        old.parent = parent;
        return;
      }
      // Rounding-level order inversion: re-open the state as a fresh label.
      it->second = std::uint32_t(labels_.size());
    }
    labels_.push_back(Label{v, parent, nb, t, key});
    popped_.push_back(0);
    q_.push(Entry{t + h, t, it->second});
  }

  /// The next label to expand (marked popped), or kNone when none is left.
  std::uint32_t pop() {
    while (!q_.empty()) {
      const std::uint32_t id = q_.top().id;
      q_.pop();
      if (popped_[id]) continue;
      if (index_.find(StateKey{labels_[id].node, labels_[id].key})->second != id) continue;
      popped_[id] = 1;
      return id;
    }
    return kNone;
  }

  const std::vector<Label>& labels() const { return labels_; }

 private:
  std::vector<Label> labels_;
  std::unordered_map<StateKey, std::uint32_t, StateHash> index_;
  std::vector<std::uint8_t> popped_;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<>> q_;
};

/// Exact-time search shared by energy- and time-optimal: states (node, key), popped in order
/// of (f, time) where f = time + weight * lower bound; best battery per state. With
/// stop_at_goal it is A* on time (the first goal pop); else Dijkstra, and the goal label with
/// the most battery wins.
LabelPath exact_time_search(const Lattice& lat, const shadow::Environment& env, std::uint32_t s,
                            std::uint32_t g, const EnergySearchConfig& c, bool stop_at_goal) {
  const Clock clock(c.max_planning_time_s);
  EdgeModel em(lat, env, c);
  const auto& p = c.vehicle;
  const double cap = p.battery_capacity_j, emin = p.battery_min_j;
  const double horizon = exact_horizon(c, em);
  auto hval = [&](std::uint32_t v) {
    return stop_at_goal ? time_lower_bound_s(lat, p, v, g) : 0.0;
  };
  ExactStates states;
  states.offer(s, 0, 0.0, p.initial_battery_j(), kNone, hval(s));
  std::size_t expanded = 0;
  std::uint32_t best_goal = kNone;
  for (std::uint32_t id; (id = states.pop()) != kNone;) {
    const Label L = states.labels()[id];
    ++expanded;
    if (L.node == g) {
      if (best_goal == kNone || L.battery > states.labels()[best_goal].battery) best_goal = id;
      if (stop_at_goal) break;
    }
    if (states.labels().size() >= c.max_labels || clock.expired())
      return stopped(SearchOutcome::LimitHit, expanded, states.labels().size());
    std::uint32_t mask = lat.move_mask(L.node);
    while (mask) {
      const int m = std::countr_zero(mask);
      mask &= mask - 1;
      const std::uint64_t key = L.key + em.key_inc(m);
      const double t = em.key_time(key);
      if (t > horizon) continue;
      const auto v = static_cast<std::uint32_t>(std::int64_t(L.node) + lat.offset(m));
      const double nb = battery_step(L.battery, em.net_cost(L.node, v, m, L.time), cap);
      if (nb >= emin) states.offer(v, key, t, nb, id, hval(v));
    }
  }
  return finished(states.labels(), best_goal, expanded);
}

}  // namespace

LabelPath energy_optimal(const Lattice& lat, const shadow::Environment& env, std::uint32_t s,
                         std::uint32_t g, const EnergySearchConfig& c) {
  if (!check_start(lat, s, g)) return {};
  if (c.time_model == TimeModel::Static) return energy_optimal_static(lat, env, s, g, c);
  return exact_time_search(lat, env, s, g, c, false);
}

// ---------------------------------------------------------------------------------------------
// Time-optimal.

LabelPath time_optimal(const Lattice& lat, const shadow::Environment& env, std::uint32_t s,
                       std::uint32_t g, const EnergySearchConfig& c) {
  if (!check_start(lat, s, g)) return {};
  if (c.time_model == TimeModel::Exact) return exact_time_search(lat, env, s, g, c, true);
  const Clock clock(c.max_planning_time_s);
  EdgeModel em(lat, env, c);
  const auto& p = c.vehicle;
  const double cap = p.battery_capacity_j, emin = p.battery_min_j;
  const double horizon = resolved_horizon(c);
  // Pareto labels (time, battery). Labels are popped in order of f = t + h with a consistent
  // h, so at one node they come out in order of time; a label is dominated iff an earlier
  // popped label at its node has at least its battery (bmax[v] holds that maximum).
  PagedArray<double> bmax(lat.size(), -kInf);
  std::vector<Label> labels;
  labels.push_back(Label{s, kNone, p.initial_battery_j(), 0.0, 0});
  struct QE {
    double f, nb;  // nb = -battery: among equal f, more battery first
    std::uint32_t id;
    bool operator>(const QE& o) const { return f != o.f ? f > o.f : nb > o.nb; }
  };
  std::priority_queue<QE, std::vector<QE>, std::greater<>> q;
  q.push(QE{time_lower_bound_s(lat, p, s, g), -labels[0].battery, 0});
  LabelPath out;
  while (!q.empty()) {
    const QE e = q.top();
    q.pop();
    const Label L = labels[e.id];
    if (!(L.battery > bmax[L.node])) continue;  // dominated
    bmax[L.node] = L.battery;
    ++out.expanded;
    if (L.node == g) {
      auto path = reconstruct(labels, e.id);
      path.expanded = out.expanded;
      path.labels = labels.size();
      return path;
    }
    if (labels.size() >= c.max_labels || clock.expired()) {
      out.outcome = SearchOutcome::LimitHit;
      out.labels = labels.size();
      return out;
    }
    std::uint32_t mask = lat.move_mask(L.node);
    while (mask) {
      const int m = std::countr_zero(mask);
      mask &= mask - 1;
      const double t = L.time + em.tau(m);
      if (t > horizon) continue;
      const auto v = static_cast<std::uint32_t>(std::int64_t(L.node) + lat.offset(m));
      const double nb = battery_step(L.battery, em.net_cost(L.node, v, m, L.time), cap);
      if (nb < emin || !(nb > bmax[v])) continue;
      labels.push_back(Label{v, e.id, nb, t, 0});
      q.push(QE{t + time_lower_bound_s(lat, p, v, g), -nb, std::uint32_t(labels.size() - 1)});
    }
  }
  out.outcome = SearchOutcome::NoFeasiblePath;
  out.labels = labels.size();
  return out;
}

LabelPath time_heuristic(const Lattice& lat, const shadow::Environment& env, std::uint32_t s,
                         std::uint32_t g, const EnergySearchConfig& c) {
  if (!check_start(lat, s, g)) return {};
  const Clock clock(c.max_planning_time_s);
  EdgeModel em(lat, env, c);
  const auto& p = c.vehicle;
  const double cap = p.battery_capacity_j, emin = p.battery_min_j;
  // Report Algorithm 2: one (time, battery) per node, closed set, battery check on relaxation.
  PagedArray<double> gt(lat.size(), kInf), bat(lat.size(), -kInf);
  PagedArray<std::uint32_t> parent(lat.size(), kNone);
  PagedArray<std::uint8_t> closed(lat.size(), 0);
  using QE = std::pair<double, std::uint32_t>;
  std::priority_queue<QE, std::vector<QE>, std::greater<>> q;
  gt[s] = 0;
  bat[s] = p.initial_battery_j();
  q.emplace(time_lower_bound_s(lat, p, s, g), s);
  LabelPath out;
  bool found = false;
  while (!q.empty()) {
    const std::uint32_t u = q.top().second;
    q.pop();
    if (closed[u]) continue;
    closed[u] = 1;
    ++out.expanded;
    if (u == g) {
      found = true;
      break;
    }
    if (clock.expired()) {
      out.outcome = SearchOutcome::LimitHit;
      return out;
    }
    std::uint32_t mask = lat.move_mask(u);
    while (mask) {
      const int m = std::countr_zero(mask);
      mask &= mask - 1;
      const auto v = static_cast<std::uint32_t>(std::int64_t(u) + lat.offset(m));
      if (closed[v]) continue;
      const double nb = battery_step(bat[u], em.net_cost(u, v, m, gt[u]), cap);
      if (nb < emin) continue;  // CheckBattery
      const double t = gt[u] + em.tau(m);
      if (t >= gt[v]) continue;
      gt[v] = t;
      bat[v] = nb;
      parent[v] = u;
      q.emplace(t + time_lower_bound_s(lat, p, v, g), v);
    }
  }
  if (!found) {
    out.outcome = SearchOutcome::NoFeasiblePath;
    return out;
  }
  out.outcome = SearchOutcome::Found;
  for (std::uint32_t v = g; v != kNone; v = parent[v]) {
    out.nodes.push_back(v);
    out.times_s.push_back(gt[v]);
    out.battery_j.push_back(bat[v]);
  }
  std::reverse(out.nodes.begin(), out.nodes.end());
  std::reverse(out.times_s.begin(), out.times_s.end());
  std::reverse(out.battery_j.begin(), out.battery_j.end());
  return out;
}

}  // namespace helio::planning
