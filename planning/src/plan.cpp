#include "helio/planning/plan.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/planning/energy.hpp"
#include "helio/planning/planner_registry.hpp"

#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <sstream>

namespace helio::planning {

const char* to_string(PlanStatus s) {
  switch (s) {
    case PlanStatus::Found:
      return "found";
    case PlanStatus::NoPath:
      return "no_path";
    case PlanStatus::InfeasibleEnergy:
      return "infeasible_energy";
    case PlanStatus::StartOccupied:
      return "start_occupied";
    case PlanStatus::GoalOccupied:
      return "goal_occupied";
    case PlanStatus::TimeOut:
      return "time_out";
  }
  return "unknown";
}

const char* to_string(Objective o) {
  switch (o) {
    case Objective::Length:
      return "length";
    case Objective::Energy:
      return "energy";
    case Objective::Time:
      return "time";
    case Objective::Privacy:
      return "privacy";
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
  auto sample = [&](const Eigen::Vector3d& p, double heading, double time, bool& lit, double& power,
                    double& rate) {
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
  s.lazy = r.lazy_lattice;
  return s;
}

namespace {

// Points on a band edge or a bounds face count as inside (rounding of geo -> local).
constexpr double kBoundaryToleranceM = 1e-9;
// OMPL/evaluation pieces: one lattice edge, sqrt(3) x resolution, plus rounding slack.
constexpr double kPieceSlack = 1 + 1e-9;

std::string fmt_point(const Eigen::Vector3d& p) {
  std::ostringstream s;
  s << "(" << p.x() << ", " << p.y() << ", " << p.z() << ")";
  return s.str();
}

/// Why `p` cannot be a start or goal of `planner`, or "" when it can: outside the map or the
/// altitude band, in a building or a no-fly core, or (lattice planners) at a blocked node.
std::string endpoint_problem(const shadow::Environment& env, const Lattice& lat,
                             const PlanRequest& req, const PlannerInfo& planner,
                             const Eigen::Vector3d& p) {
  const auto b = env.bounds();
  const Eigen::Vector3d tol = Eigen::Vector3d::Constant(kBoundaryToleranceM);
  if (!p.allFinite()) return "is not finite";
  if (!Eigen::AlignedBox3d(b.min() - tol, b.max() + tol).contains(p))
    return "is outside the map (bounds " + fmt_point(b.min()) + " .. " + fmt_point(b.max()) + ")";
  if (p.z() < req.vehicle.z_min_m - kBoundaryToleranceM ||
      p.z() > req.vehicle.z_max_m + kBoundaryToleranceM) {
    std::ostringstream s;
    s << "is outside the altitude band z_min_m .. z_max_m = " << req.vehicle.z_min_m << " .. "
      << req.vehicle.z_max_m << " m";
    return s.str();
  }
  if (env.occupied(p)) return "is inside a building";
  if (req.privacy && req.privacy->no_fly(p)) return "is inside a no-fly zone";
  if (!planner.on_lattice) return "";
  const auto n = lat.nearest_node(p);
  if (!n) return "is outside the lattice";
  if (!lat.free(*n)) return "snaps to a blocked lattice node (occupied or too little clearance)";
  return "";
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

namespace {
PlanResult plan_on(const shadow::Environment& env, const Lattice& lat, const PlanRequest& req,
                   PlanWorkspace* workspace);
}  // namespace

PlanResult plan(const shadow::Environment& env, const PlanRequest& req) {
  req.vehicle.validate("plan request: vehicle");
  const auto t0 = std::chrono::steady_clock::now();
  std::function<bool(const Eigen::Vector3d&)> blocked;
  if (req.privacy) {
    req.privacy->validate("plan request: privacy");
    const PrivacyModel* pm = &*req.privacy;
    blocked = [pm](const Eigen::Vector3d& p) { return pm->no_fly(p); };
  }
  const Lattice lattice(env, lattice_spec_for(req), blocked);
  const double ms = ms_since(t0);
  auto r = plan(env, lattice, req);
  r.lattice_time_ms = ms;
  return r;
}

PlanResult plan(const shadow::Environment& env, const Lattice& lat, const PlanRequest& req) {
  return plan_on(env, lat, req, nullptr);
}

PlanResult plan(const shadow::Environment& env, const Lattice& lat, const PlanRequest& req,
                PlanWorkspace& workspace) {
  return plan_on(env, lat, req, &workspace);
}

namespace {

PlanResult plan_on(const shadow::Environment& env, const Lattice& lat, const PlanRequest& req,
                   PlanWorkspace* workspace) {
  req.vehicle.validate("plan request: vehicle");
  if (req.privacy) req.privacy->validate("plan request: privacy");
  const PlannerInfo& planner =
      resolve_planner(req.planner, req.objective, req.privacy.has_value(), "plan request: planner");
  PlanResult res;
  res.objective = req.objective;
  res.planner = std::string(planner.name);
  const auto clock0 = std::chrono::steady_clock::now();
  const std::string start_problem = endpoint_problem(env, lat, req, planner, req.start);
  const std::string goal_problem = endpoint_problem(env, lat, req, planner, req.goal);
  if (!start_problem.empty() || !goal_problem.empty()) {
    const bool start = !start_problem.empty();
    res.status = start ? PlanStatus::StartOccupied : PlanStatus::GoalOccupied;
    res.reason = (start ? "start " + fmt_point(req.start) + " " + start_problem
                        : "goal " + fmt_point(req.goal) + " " + goal_problem);
    res.planning_time_ms = ms_since(clock0);
    return res;
  }
  // Continuous planners need no node; 0 is never read by them.
  const auto s = planner.on_lattice ? *lat.nearest_node(req.start) : 0u;
  const auto g = planner.on_lattice ? *lat.nearest_node(req.goal) : 0u;
  PlannerOutput out = planner.run(PlannerInput{env, lat, req, s, g, workspace});
  res.planning_time_ms = ms_since(clock0);
  res.status = out.status;
  res.reason = std::move(out.reason);
  res.nodes_expanded = out.nodes_expanded;
  if (out.status != PlanStatus::Found) return res;
  const double piece = std::sqrt(3.0) * lat.resolution() * kPieceSlack;
  const PrivacyModel* privacy = req.privacy ? &*req.privacy : nullptr;
  res.metrics =
      evaluate_path(env, req.vehicle, out.vertices, req.departure, piece, privacy, &res.path);
  std::ostringstream why;
  why << "path with " << out.vertices.size() << " vertices";
  if (!res.metrics.feasible)
    why << "; battery falls to " << res.metrics.battery_min_j
        << " J, below E_min = " << req.vehicle.battery_min_j << " J";
  res.reason = why.str();
  return res;
}

}  // namespace

void to_json(nlohmann::json& j, const TimedWaypoint& w) {
  j = {{"position", {w.position.x(), w.position.y(), w.position.z()}},
       {"time_s", w.time_s},
       {"battery_j", w.battery_j},
       {"sunlit", w.sunlit},
       {"solar_power_w", w.solar_power_w}};
}

void to_json(nlohmann::json& j, const PathMetrics& m) {
  j = {{"flight_time_s", m.flight_time_s},       {"path_length_m", m.path_length_m},
       {"energy_used_j", m.energy_used_j},       {"solar_gained_j", m.solar_gained_j},
       {"net_energy_j", m.net_energy_j},         {"battery_min_j", m.battery_min_j},
       {"battery_final_j", m.battery_final_j},   {"feasible", m.feasible},
       {"time_in_shadow_s", m.time_in_shadow_s}, {"privacy_cost", m.privacy_cost}};
}

void to_json(nlohmann::json& j, const PlanResult& r) {
  j = nlohmann::json::object();
  j["status"] = to_string(r.status);
  j["reason"] = r.reason;
  j["planner"] = r.planner;
  j["objective"] = to_string(r.objective);
  j["path"] = r.path;
  j["summary"] = r.metrics;
  j["summary"]["nodes_expanded"] = r.nodes_expanded;
  j["summary"]["planning_time_ms"] = r.planning_time_ms;
  j["summary"]["lattice_time_ms"] = r.lattice_time_ms;
}

}  // namespace helio::planning
