#include "helio/planning/plan.hpp"

#include "helio/planning/astar.hpp"
#include "helio/planning/energy.hpp"
#include "helio/mapping/errors.hpp"
#include "ompl_baselines.hpp"

#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <sstream>

namespace helio::planning {

const char* to_string(PlanStatus s) {
  switch (s) {
    case PlanStatus::Found: return "found";
    case PlanStatus::NoPath: return "no_path";
    case PlanStatus::InfeasibleEnergy: return "infeasible_energy";
    case PlanStatus::StartOccupied: return "start_occupied";
    case PlanStatus::GoalOccupied: return "goal_occupied";
    case PlanStatus::TimeOut: return "time_out";
  }
  return "unknown";
}

const char* to_string(Objective o) {
  switch (o) {
    case Objective::Length: return "length";
    case Objective::Energy: return "energy";
    case Objective::Time: return "time";
    case Objective::Privacy: return "privacy";
  }
  return "unknown";
}

PathMetrics evaluate_path(const shadow::Environment& env, const VehicleParams& vp,
                          const std::vector<Eigen::Vector3d>& vertices, shadow::UtcTime t0,
                          double max_piece_m, const PrivacyModel* privacy,
                          std::vector<TimedWaypoint>* waypoints) {
  PathMetrics m;
  if (waypoints) waypoints->clear();
  double b = vp.initial_battery_j();
  const double cap = vp.battery_capacity_j, emin = vp.battery_min_j;
  m.battery_min_j = b;
  m.feasible = b >= emin;
  double t = 0;
  auto sample = [&](const Eigen::Vector3d& p, double heading, double time, bool& lit,
                    double& power, double& rate) {
    const shadow::UtcTime when{t0.unix_s + time};
    lit = env.sunlit(p, when);
    power = vp.solar_source == SolarSource::Constant ? (lit ? vp.constant_solar_power_w() : 0.0)
                                                     : solar_power_at(env, vp, p, heading, when);
    rate = privacy ? privacy->rate(p) : 0.0;
  };
  if (vertices.empty()) return m;
  {
    bool lit;
    double pw, rate;
    const double h = vertices.size() > 1 ? heading_of(vertices[1] - vertices[0]) : 0.0;
    sample(vertices[0], h, 0.0, lit, pw, rate);
    if (waypoints) waypoints->push_back(TimedWaypoint{vertices[0], 0.0, b, lit, pw});
  }
  for (std::size_t i = 0; i + 1 < vertices.size(); ++i) {
    const Eigen::Vector3d a = vertices[i], d = vertices[i + 1] - vertices[i];
    const double len = d.norm();
    const double dh = std::hypot(d.x(), d.y());
    const auto sc = segment_cost(vp, dh, d.z());
    const double heading = heading_of(d);
    const int n = std::max(1, static_cast<int>(std::ceil(len / max_piece_m - 1e-9)));
    const double dt = sc.duration_s / n, de = sc.consumed_j / n;
    bool lit0, lit1;
    double p0, p1, r0, r1;
    sample(a, heading, t, lit0, p0, r0);
    for (int k = 1; k <= n; ++k) {
      const Eigen::Vector3d q = a + d * (double(k) / n);
      sample(q, heading, t + dt, lit1, p1, r1);
      const double gain = 0.5 * dt * (p0 + p1);
      m.energy_used_j += de;
      m.solar_gained_j += gain;
      m.time_in_shadow_s += 0.5 * dt * ((lit0 ? 0.0 : 1.0) + (lit1 ? 0.0 : 1.0));
      m.privacy_cost += 0.5 * dt * (r0 + r1);
      b = battery_step(b, de - gain, cap);
      m.battery_min_j = std::min(m.battery_min_j, b);
      if (b < emin) m.feasible = false;
      t += dt;
      lit0 = lit1;
      p0 = p1;
      r0 = r1;
    }
    m.path_length_m += len;
    if (waypoints) waypoints->push_back(TimedWaypoint{vertices[i + 1], t, b, lit1, p1});
  }
  m.flight_time_s = t;
  m.battery_final_j = b;
  m.net_energy_j = m.energy_used_j - m.solar_gained_j;
  return m;
}

LatticeSpec lattice_spec_for(const PlanRequest& r) {
  LatticeSpec s;
  s.resolution_m = r.resolution_m;
  s.clearance_m = r.clearance_m;
  s.z_min_m = r.vehicle.z_min_m;
  s.z_max_m = r.vehicle.z_max_m;
  return s;
}

namespace {

std::string default_planner(Objective o) {
  switch (o) {
    case Objective::Length: return "astar";
    case Objective::Energy: return "energy_optimal";
    case Objective::Time: return "time_optimal";
    case Objective::Privacy: return "privacy_dp";
  }
  return "astar";
}

std::string fmt_point(const Eigen::Vector3d& p) {
  std::ostringstream s;
  s << "(" << p.x() << ", " << p.y() << ", " << p.z() << ")";
  return s.str();
}

}  // namespace

PlanResult plan(const shadow::Environment& env, const PlanRequest& req) {
  req.vehicle.validate("plan request vehicle");
  const auto t0 = std::chrono::steady_clock::now();
  const auto spec = lattice_spec_for(req);
  std::function<bool(const Eigen::Vector3d&)> blocked;
  if (req.privacy) {
    req.privacy->validate("plan request privacy");
    const PrivacyModel* pm = &*req.privacy;
    blocked = [pm](const Eigen::Vector3d& p) { return pm->no_fly(p); };
  }
  const Lattice lattice(env, spec, blocked);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  auto r = plan(env, lattice, req);
  r.lattice_time_ms = ms;
  return r;
}

PlanResult plan(const shadow::Environment& env, const Lattice& lat, const PlanRequest& req) {
  req.vehicle.validate("plan request vehicle");
  if (req.privacy) req.privacy->validate("plan request privacy");
  PlanResult res;
  res.objective = req.objective;
  res.planner = req.planner.empty() ? default_planner(req.objective) : req.planner;
  const std::string& name = res.planner;
  static const char* known[] = {"astar",         "astar_heap",     "dijkstra",
                                "smoothed_astar", "rrt",           "rrtstar",
                                "energy_optimal", "time_optimal",  "time_heuristic",
                                "privacy_dp"};
  bool ok = false;
  for (const char* k : known) ok = ok || name == k;
  if (!ok) throw RangeError("plan request: unknown planner '" + name + "'");
  const PrivacyModel* privacy = req.privacy ? &*req.privacy : nullptr;
  const double piece = std::sqrt(3.0) * lat.resolution() * (1 + 1e-9);
  const auto clock0 = std::chrono::steady_clock::now();
  auto finish = [&](const std::vector<Eigen::Vector3d>& vertices) {
    res.planning_time_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - clock0)
            .count();
    res.metrics = evaluate_path(env, req.vehicle, vertices, req.departure, piece, privacy,
                                &res.path);
    res.status = PlanStatus::Found;
    std::ostringstream s;
    s << "path with " << vertices.size() << " vertices";
    if (!res.metrics.feasible)
      s << "; battery falls to " << res.metrics.battery_min_j << " J, below E_min = "
        << req.vehicle.battery_min_j << " J";
    res.reason = s.str();
    return res;
  };
  auto stamp = [&] {
    res.planning_time_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - clock0)
            .count();
    return res;
  };

  if (name == "rrt" || name == "rrtstar") {
    const auto o = detail::ompl_plan(env, req, name == "rrtstar", lat.resolution() / 2);
    if (!o.start_valid) {
      res.status = PlanStatus::StartOccupied;
      res.reason = "start " + fmt_point(req.start) + " is occupied, outside the altitude band or no-fly";
      return stamp();
    }
    if (!o.goal_valid) {
      res.status = PlanStatus::GoalOccupied;
      res.reason = "goal " + fmt_point(req.goal) + " is occupied, outside the altitude band or no-fly";
      return stamp();
    }
    if (!o.exact) {
      res.status = PlanStatus::TimeOut;
      res.reason = "OMPL found no exact solution within " +
                   std::to_string(req.limits.sampling_time_s) + " s";
      return stamp();
    }
    return finish(o.path);
  }

  const auto s = lat.nearest_node(req.start), g = lat.nearest_node(req.goal);
  if (!s || !lat.free(*s)) {
    res.status = PlanStatus::StartOccupied;
    res.reason = "start " + fmt_point(req.start) +
                 (s ? " snaps to a blocked lattice node" : " is outside the lattice");
    return stamp();
  }
  if (!g || !lat.free(*g)) {
    res.status = PlanStatus::GoalOccupied;
    res.reason = "goal " + fmt_point(req.goal) +
                 (g ? " snaps to a blocked lattice node" : " is outside the lattice");
    return stamp();
  }
  auto to_vertices = [&](const std::vector<std::uint32_t>& nodes) {
    std::vector<Eigen::Vector3d> v;
    v.reserve(nodes.size());
    for (auto n : nodes) v.push_back(lat.position(n));
    return v;
  };
  auto connected = [&]() {
    ShortestPathSearch sp(lat);
    return sp.run(*s, *g).found;
  };

  if (name == "astar" || name == "astar_heap" || name == "dijkstra" || name == "smoothed_astar") {
    ShortestPathSearch sp(lat);
    const auto gp = sp.run(*s, *g, name == "astar_heap" ? QueueKind::BinaryHeap : QueueKind::Bucket,
                           req.limits.max_expansions, name == "dijkstra" ? 0.0 : 1.0);
    res.nodes_expanded = gp.expanded;
    if (!gp.found) {
      res.status = gp.limit_hit ? PlanStatus::TimeOut : PlanStatus::NoPath;
      res.reason = gp.limit_hit ? "expansion limit reached" : "start and goal are not connected";
      return stamp();
    }
    return finish(to_vertices(name == "smoothed_astar" ? smooth_path(lat, gp.nodes) : gp.nodes));
  }

  if (name == "privacy_dp") {
    if (!privacy) throw RangeError("plan request: planner 'privacy_dp' needs a privacy model");
    std::size_t steps = req.limits.max_privacy_steps;
    if (steps == 0) {
      const auto a = lat.coords(*s), b = lat.coords(*g);
      steps = 4 * static_cast<std::size_t>((a - b).cwiseAbs().maxCoeff()) + 10;
    }
    if (double(steps + 1) * double(lat.size()) > 2e9) {
      res.status = PlanStatus::TimeOut;
      res.reason = "privacy DP would need more than 2 GB of stage memory";
      return stamp();
    }
    const auto pp = privacy_dp(lat, *privacy, req.vehicle, *s, *g, steps);
    res.nodes_expanded = pp.expanded;
    if (!pp.found) {
      const bool conn = connected();
      res.status = conn ? PlanStatus::TimeOut : PlanStatus::NoPath;
      res.reason = conn ? "goal not reachable within " + std::to_string(steps) + " DP stages"
                        : "start and goal are not connected";
      return stamp();
    }
    return finish(to_vertices(pp.nodes));
  }

  EnergySearchConfig c;
  c.vehicle = req.vehicle;
  c.time_model = req.time_model;
  c.departure = req.departure;
  c.horizon_s = req.limits.max_flight_time_s;
  c.max_labels = req.limits.max_labels;
  c.max_planning_time_s = req.limits.max_planning_time_s;
  LabelPath lp;
  if (name == "energy_optimal") lp = energy_optimal(lat, env, *s, *g, c);
  else if (name == "time_optimal") lp = time_optimal(lat, env, *s, *g, c);
  else lp = time_heuristic(lat, env, *s, *g, c);
  res.nodes_expanded = lp.expanded;
  if (lp.outcome == SearchOutcome::LimitHit) {
    res.status = PlanStatus::TimeOut;
    res.reason = "label or planning-time limit reached";
    return stamp();
  }
  if (lp.outcome == SearchOutcome::NoFeasiblePath) {
    const bool conn = connected();
    res.status = conn ? PlanStatus::InfeasibleEnergy : PlanStatus::NoPath;
    res.reason = conn ? (name == "time_heuristic"
                             ? "the heuristic found no path that keeps the battery >= E_min"
                             : "every path breaks the energy floor E_min (within the horizon)")
                      : "start and goal are not connected";
    return stamp();
  }
  return finish(to_vertices(lp.nodes));
}

std::string PlanResult::to_json() const {
  nlohmann::json j;
  j["status"] = helio::planning::to_string(status);
  j["reason"] = reason;
  j["planner"] = planner;
  j["objective"] = helio::planning::to_string(objective);
  auto& p = j["path"] = nlohmann::json::array();
  for (const auto& w : path)
    p.push_back({{"position", {w.position.x(), w.position.y(), w.position.z()}},
                 {"time_s", w.time_s},
                 {"battery_j", w.battery_j},
                 {"sunlit", w.sunlit},
                 {"solar_power_w", w.solar_power_w}});
  j["summary"] = {{"flight_time_s", metrics.flight_time_s},
                  {"path_length_m", metrics.path_length_m},
                  {"energy_used_j", metrics.energy_used_j},
                  {"solar_gained_j", metrics.solar_gained_j},
                  {"net_energy_j", metrics.net_energy_j},
                  {"battery_min_j", metrics.battery_min_j},
                  {"battery_final_j", metrics.battery_final_j},
                  {"feasible", metrics.feasible},
                  {"time_in_shadow_s", metrics.time_in_shadow_s},
                  {"privacy_cost", metrics.privacy_cost},
                  {"nodes_expanded", nodes_expanded},
                  {"planning_time_ms", planning_time_ms},
                  {"lattice_time_ms", lattice_time_ms}};
  return j.dump(2);
}

}  // namespace helio::planning
