// The closed loop (docs/avoidance.md): truth (vehicle, obstacles, city) -> sensor -> perception
// -> control (pure pursuit, reactive law, switching laws 1 and 2, replanning) -> kinematics,
// with the energy account of the report (P(v) out, solar gain in at the simulated UTC time).
#include "helio/avoidance/perception.hpp"
#include "helio/avoidance/sensor.hpp"
#include "helio/avoidance/simulator.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/planning/plan.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>

namespace helio::avoidance {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::shared_ptr<const WorldCaster> make_caster(const planning::ScenarioWorld& world) {
  const double ground = world.env->bounds().min().z();
  if (world.prisms) return std::make_shared<BoxCaster>(world.prisms->prisms, ground);
  if (world.bundle) return std::make_shared<MeshCaster>(world.bundle->mesh, ground);
  return nullptr;
}

std::vector<Eigen::Vector2d> horizontal(const planning::PlanResult& r) {
  std::vector<Eigen::Vector2d> out;
  for (const auto& w : r.path) out.emplace_back(w.position.x(), w.position.y());
  return out;
}

/// Fraction of the safety distance below which a predicted turn counts as a collision
/// course (long-way turns, see simulate()).
constexpr double kLongWayClearance = 0.2;

/// Velocity of the vehicle relative to an obstacle when flying along `dir` at speed v.
bool course_clear(const Eigen::Vector2d& p, double dir, double v,
                  const std::vector<ObstacleEstimate>& threats, double margin, double alpha) {
  for (const auto& o : threats) {
    const Eigen::Vector2d rel = v * Eigen::Vector2d(std::cos(dir), std::sin(dir)) - o.velocity;
    if (vision_cone(p, o, margin, alpha).contains(std::atan2(rel.y(), rel.x()))) return false;
  }
  return true;
}

/// Distance from p (inside the map, free) to the nearest building or the ground, m.
/// Environment::clearance also measures to the faces of the mapped box, which are no
/// obstacles: a vehicle leaving the map crossed them and was counted as colliding. Prism
/// scenes: the prisms and the ground exactly; other worlds: the clearance, floored at
/// `floor_m` (no collision) when the nearest box face (sides, top) is at least as close (a
/// building behind that face cannot be told apart through the interface).
double building_distance(const planning::ScenarioWorld& world, const shadow::Environment& env,
                         const Eigen::Vector3d& p, double floor_m) {
  const Eigen::AlignedBox3d& b = env.bounds();
  if (world.prisms) {
    double d = p.z() - b.min().z();
    for (const auto& q : world.prisms->prisms) d = std::min(d, std::sqrt(q.squaredExteriorDistance(p)));
    return d;
  }
  const double c = env.clearance(p);
  const double face = std::min({p.x() - b.min().x(), b.max().x() - p.x(), p.y() - b.min().y(),
                                b.max().y() - p.y(), b.max().z() - p.z()});
  return c >= face - 1e-9 ? std::max(c, floor_m) : c;
}

}  // namespace

void check_scenario(const DynamicScenario& sc, const planning::ScenarioWorld& world) {
  const planning::PlanRequest req = planning::make_request(sc.mission, world);
  const double margin = sc.kinematics.body_radius_m;
  for (std::size_t i = 0; i < sc.obstacles.size(); ++i) {
    const auto& o = sc.obstacles[i];
    const double d = o.distance(req.start, 0.0);
    if (d <= margin)
      throw RangeError(sc.mission.file + ": avoidance.obstacles[" + std::to_string(i) + "] '" +
                       o.name + "' starts on the vehicle (distance from the start " +
                       std::to_string(d) + " m <= body radius " + std::to_string(margin) +
                       " m): a collision at t = 0 cannot be avoided");
  }
}

SimResult simulate(const DynamicScenario& sc, const planning::ScenarioWorld& world,
                   SimMode mode) {
  const std::string where = sc.mission.file.empty() ? "scenario" : sc.mission.file;
  sc.kinematics.validate(where + ": avoidance.kinematics");
  sc.sensor.validate(where + ": avoidance.sensor");
  sc.perception.validate(where + ": avoidance.perception");
  sc.controller.validate(where + ": avoidance.controller");
  sc.sim.validate(where + ": avoidance.simulation");
  check_scenario(sc, world);
  const shadow::Environment& env = *world.env;
  const auto& K = sc.kinematics;
  const auto& C = sc.controller;
  const auto& veh = sc.mission.request.vehicle;
  planning::PlanRequest req = planning::make_request(sc.mission, world);
  const Eigen::Vector2d goal = req.goal.head<2>();
  const double z = K.altitude_m;

  SimResult r;
  r.mode = mode;
  for (const auto& o : sc.obstacles) r.obstacles.push_back({o.name, o.bounding_radius(), {}});

  // The online energy-aware plan (hybrid, global) through the environment interface.
  std::vector<Eigen::Vector2d> path;
  if (mode != SimMode::Reactive) {
    const auto t0 = Clock::now();
    const planning::PlanResult pr = planning::plan(env, req);
    r.plan_time_s = seconds_since(t0);
    if (pr.status != planning::PlanStatus::Found || pr.path.empty()) {
      r.outcome = SimOutcome::NoPlan;
      r.reason = std::string("planner ") + pr.planner + ": " + planning::to_string(pr.status) +
                 " (" + pr.reason + ")";
      r.battery_final_j = r.battery_min_j = veh.initial_battery_j();
      return r;
    }
    path = horizontal(pr);
    r.plan = path;
  }

  RangeSensor sensor(sc.sensor, make_caster(world), sc.sim.seed);
  Tracker tracker(sc.perception);
  const shadow::Environment* known = mode == SimMode::Reactive ? nullptr : &env;

  VehicleState s;
  s.x = req.start.x();
  s.y = req.start.y();
  const Eigen::Vector2d first = path.size() > 1 ? path[1] : goal;
  s.heading = std::atan2(first.y() - s.y, first.x() - s.x);
  s.speed = K.speed_mps;

  const double dt = sc.sim.dt_s;
  const double straight = (goal - s.position()).norm();
  const double t_max = sc.sim.max_time_s > 0 ? sc.sim.max_time_s : 4 * straight / K.speed_mps + 60;
  const int sensor_every = std::max(1, int(std::lround(1.0 / (sc.sensor.rate_hz * dt))));
  const int solar_every = std::max(1, int(std::lround(sc.sim.solar_interval_s / dt)));
  const double margin = C.safety_distance_m + K.body_radius_m;
  double battery = veh.initial_battery_j();
  r.battery_min_j = battery;
  double solar_w = 0;
  bool sunlit = false, inside = false, avoiding = false;
  int keep_edge = 0, keep_id = -1;  // the edge chosen in the current manoeuvre
  std::size_t seg_from = 0;
  double last_replan = -1e9;
  double verr2 = 0;
  std::size_t verr_n = 0;
  std::vector<std::vector<Eigen::Vector2d>> track_log;  // by track id
  r.min_clearance_m = r.min_obstacle_distance_m = std::numeric_limits<double>::infinity();
  const shadow::UtcTime dep = req.departure;
  const auto wall0 = Clock::now();

  long k = 0;
  double t = 0;
  bool done = false;
  for (;; ++k) {
    t = double(k) * dt;
    const Eigen::Vector3d p(s.x, s.y, z);
    // Truth: distances and collisions.
    double d_obs = std::numeric_limits<double>::infinity();
    for (const auto& o : sc.obstacles) d_obs = std::min(d_obs, o.distance(p, t) - K.body_radius_m);
    // Where the map knows nothing (outside it) there is no building to hit: a step there
    // is logged, not counted as a collision.
    const shadow::Occupancy state = env.occupancy(p);
    if (state == shadow::Occupancy::unknown) ++r.steps_outside_map;
    const double d_bld = state == shadow::Occupancy::unknown
                             ? std::numeric_limits<double>::infinity()
                         : state == shadow::Occupancy::occupied
                             ? -K.body_radius_m
                             : building_distance(world, env, p, K.body_radius_m) - K.body_radius_m;
    const double nearest = std::min(d_obs, d_bld);
    r.min_clearance_m = std::min(r.min_clearance_m, nearest);
    r.min_obstacle_distance_m = std::min(r.min_obstacle_distance_m, d_obs);
    const bool now_inside = d_obs < 0 || d_bld < 0;
    if (now_inside && !inside) ++r.collisions;
    inside = now_inside;

    // Energy: the report's P(v) (constant power at cruise) out, solar in.
    if (k % solar_every == 0) {
      const shadow::UtcTime now{dep.unix_s + t};
      sunlit = env.sunlit(p, now);
      if (veh.solar_source == planning::SolarSource::Constant) {
        solar_w = sunlit ? veh.constant_solar_power_w() : 0.0;
      } else {
        shadow::Pose pose;
        pose.position = p;
        pose.heading_rad = std::numbers::pi / 2 - s.heading;  // from north, eastward
        solar_w = env.solar_power(pose, now);
      }
    }

    // Perception.
    int sensor_status = 0;
    if (k % sensor_every == 0) {
      const SensorFrame f = sensor.scan(p, s.heading, sc.obstacles, t);
      auto clusters = extract_clusters(f.cloud, known, sc.perception);
      correct_for_viewpoint(clusters, p);
      const Eigen::Vector2d pv = s.position();
      const double heading = s.heading, fov = sc.sensor.h_fov_rad, range = sc.sensor.range_m;
      tracker.update(clusters, t, [&](const Eigen::Vector2d& q) {
        const Eigen::Vector2d d = q - pv;
        return d.norm() < range &&
               std::abs(wrap_angle(std::atan2(d.y(), d.x()) - heading)) < fov / 2;
      });
      ++r.frames;
      for (const auto& tr : tracker.tracks()) {
        if (tr.id >= int(track_log.size())) track_log.resize(std::size_t(tr.id) + 1);
        if (tr.last_seen_s == t) track_log[std::size_t(tr.id)].push_back(tr.x.head<2>());
        // Velocity error of confirmed tracks against the obstacle they lie on (truth).
        if (tr.hits < 10 || tr.last_seen_s != t) continue;
        for (const auto& o : sc.obstacles) {
          if ((o.centre(t).head<2>() - tr.x.head<2>()).norm() > o.bounding_radius() + 1.0) continue;
          const double e = (tr.x.tail<2>() - o.velocity_at(t).head<2>()).norm();
          verr2 += e * e;
          ++verr_n;
          r.velocity_error_max_mps = std::max(r.velocity_error_max_mps, e);
          break;
        }
      }
      for (std::size_t i = 0; i < sc.obstacles.size(); ++i)
        r.obstacles[i].truth.push_back(sc.obstacles[i].centre(t).head<2>());
    } else {
      tracker.predict_to(t);
    }
    const auto est = tracker.estimates(2);
    std::vector<ObstacleEstimate> threats;
    for (const auto& o : est) {
      const double d = (o.centre - s.position()).norm() - o.radius_m;
      if (d <= sc.sensor.range_m) sensor_status = 1;
      if (d <= C.trigger_distance_m) threats.push_back(o);
    }

    // Goal and time-out.
    if ((s.position() - goal).norm() <= C.goal_tolerance_m) {
      r.reached_goal = true;
      r.outcome = SimOutcome::ReachedGoal;
      r.reason = "within " + std::to_string(C.goal_tolerance_m) + " m of the goal";
      done = true;
    } else if (t >= t_max) {
      r.outcome = SimOutcome::Timeout;
      r.reason = "goal not reached within " + std::to_string(t_max) + " s";
      done = true;
    }

    // Lookahead point p*: on the plan (hybrid, global), the goal itself (reactive).
    Eigen::Vector2d target = goal;
    double path_dist = 0;
    if (!path.empty()) {
      const PathProgress pg = closest_on_path(path, s.position(), seg_from);
      seg_from = pg.segment;
      path_dist = pg.distance_m;
      target = point_along(path, pg.along_m + C.lookahead_m);
    }
    const Eigen::Vector2d to_t = target - s.position();
    const double bearing_t = std::atan2(to_t.y(), to_t.x());

    // Control.
    double v = K.speed_mps;
    // Pure pursuit u = v k. A p* farther than L (the goal for reactive, the path after an
    // avoidance detour) is pulled in to L along the line of sight, or the arc becomes so
    // wide that the vehicle drifts away.
    const Eigen::Vector2d aim =
        to_t.norm() > C.lookahead_m ? Eigen::Vector2d(s.position() + C.lookahead_m * to_t.normalized())
                                    : target;
    double u = v * pure_pursuit_curvature(s, aim);
    if (mode != SimMode::Global) {
      // Switching law 1 (report: d_i <= D), taken to mean an obstacle within D that the
      // current course runs into (its relative velocity inside the cone widened by half of
      // alpha_safe); an obstacle passing clear within D does not divert the vehicle.
      // Switching law 2: oriented towards p* and that course clear of the cones widened by
      // the full alpha_safe (or nothing within D). The two widths give the hysteresis that
      // keeps the modes from chattering.
      if (!avoiding && !threats.empty() &&
          !course_clear(s.position(), s.heading, std::max(s.speed, K.v_min_mps), threats, margin,
                        0.5 * C.alpha_safe_rad)) {
        avoiding = true;
        keep_edge = 0;
        ++r.avoidance_switches;
      } else if (avoiding) {
        const bool oriented = std::abs(wrap_angle(bearing_t - s.heading)) < C.heading_tolerance_rad;
        if (threats.empty() ||
            (oriented && course_clear(s.position(), bearing_t, K.speed_mps, threats, margin,
                                      C.alpha_safe_rad)))
          avoiding = false;
      }
      if (avoiding) {
        // The most imminent obstacle decides; the others veto an edge that runs into them.
        std::size_t m = 0;
        double best = std::numeric_limits<double>::infinity();
        for (std::size_t i = 0; i < threats.size(); ++i) {
          const double d = (threats[i].centre - s.position()).norm() - threats[i].radius_m;
          if (d < best) best = d, m = i;
        }
        std::vector<VisionCone> others;
        for (std::size_t i = 0; i < threats.size(); ++i)
          if (i != m) others.push_back(vision_cone(s.position(), threats[i], margin, C.alpha_safe_rad));
        const shadow::SunPosition sun = env.sun(shadow::UtcTime{dep.unix_s + t});
        // Hybrid knows the map: an edge that runs into a known building within D is vetoed.
        std::function<bool(double)> into_building;
        if (known)
          into_building = [&](double dir) {
            const Eigen::Vector2d u2(std::cos(dir), std::sin(dir));
            for (double a = 2; a <= C.trigger_distance_m; a += 2) {
              const Eigen::Vector3d q(s.x + a * u2.x(), s.y + a * u2.y(), z);
              if (env.clearance(q) < C.safety_distance_m) return true;
            }
            return false;
          };
        if (threats[m].id != keep_id) keep_edge = 0;  // a new obstacle: choose afresh
        const ReactiveCommand cmd = reactive_command(s, threats[m], sun.direction_enu.head<2>(),
                                                     C, K, others, into_building, keep_edge);
        keep_edge = cmd.boundary;
        keep_id = threats[m].id;
        u = sliding_mode_turn_rate(s.heading, cmd.heading, K.u_max_rad_s, dt);
        v = cmd.speed;
        // A large heading change (the kept edge vetoed, the other edge behind) swept the
        // short way round can carry the vehicle through the obstacle it avoids (Monte
        // Carlo seed 32): fly both turns at u_max against the obstacle's constant-velocity
        // prediction and take the long way when the short one comes within a fifth of the
        // safety distance and the long one stays farther off. (At the full safety distance
        // the vehicle looped round static obstacles: the long way is a detour of its own.)
        const double err = wrap_angle(cmd.heading - s.heading);
        if (std::abs(err) > K.u_max_rad_s * dt) {
          auto turn_clearance = [&](double sign, double sweep) {
            VehicleState q = s;
            Eigen::Vector2d c = threats[m].centre;
            double m_clear = std::numeric_limits<double>::infinity();
            for (double turned = 0; turned < sweep; turned += K.u_max_rad_s * dt) {
              q = step(q, v, sign * K.u_max_rad_s, dt, K);
              c += dt * threats[m].velocity;
              m_clear = std::min(m_clear, (q.position() - c).norm() - threats[m].radius_m -
                                              K.body_radius_m);
            }
            return m_clear;
          };
          const double sgn = err > 0 ? 1.0 : -1.0;
          const double short_way = turn_clearance(sgn, std::abs(err));
          if (short_way < kLongWayClearance * C.safety_distance_m) {
            const double long_way = turn_clearance(-sgn, 2 * std::numbers::pi - std::abs(err));
            if (long_way > short_way) u = -sgn * K.u_max_rad_s;
          }
        }
      } else if (mode == SimMode::Hybrid && C.replan_distance_m > 0 &&
                 path_dist > C.replan_distance_m && t - last_replan >= C.replan_interval_s) {
        // Strayed too far from the plan: replan from here (the planner's start snaps to the
        // lattice; a failed replan keeps the old path).
        last_replan = t;
        planning::PlanRequest q = req;
        q.start = p;
        q.departure = shadow::UtcTime{dep.unix_s + t};
        const planning::PlanResult pr = planning::plan(env, q);
        if (pr.status == planning::PlanStatus::Found && pr.path.size() >= 2) {
          path = horizontal(pr);
          seg_from = 0;
          ++r.replans;
        }
      }
    }
    // Map guard (hybrid only; not in the report): the report leaves buildings to the plan,
    // but a detour round an unknown obstacle can end next to a building, out of the plan's
    // clearance. When the course ahead within the turning distance 2 v / u_max + d_safe
    // comes closer than d_safe to a known building, turn at u_max to the side whose probes
    // (45 and 90 deg off the heading) are clearer of buildings -- unless the tracked
    // obstacles (constant velocity, over the time the probes take to fly) come within d_safe
    // on that side while the other side is clear of buildings by d_safe: then that side. A
    // guard blind to the tracks steered the vehicle into moving obstacles (Monte Carlo seeds
    // 32, 93); buildings keep priority because they are certain and the tracks are not.
    bool guard = false;
    if (mode == SimMode::Hybrid) {
      const double vg = std::max(v, K.v_min_mps);
      const double reach = 2 * vg / K.u_max_rad_s + C.safety_distance_m;
      auto min_clear = [&](double dir, double len) {
        double m = std::numeric_limits<double>::infinity();
        for (double a = 1; a <= len; a += 1)
          m = std::min(m, env.clearance(Eigen::Vector3d(s.x + a * std::cos(dir),
                                                        s.y + a * std::sin(dir), z)));
        return m;
      };
      // Closest approach (surface distance, m) to the tracked obstacles when flying along
      // dir at vg for `len` metres: relative motion d0 + (v dir - v_o) tau, tau in [0, len/vg].
      auto obstacle_clear = [&](double dir, double len) {
        double m = std::numeric_limits<double>::infinity();
        const Eigen::Vector2d vel = vg * Eigen::Vector2d(std::cos(dir), std::sin(dir));
        for (const auto& o : est) {
          const Eigen::Vector2d d0 = s.position() - o.centre, w = vel - o.velocity;
          const double tau = std::clamp(w.squaredNorm() > 0 ? -d0.dot(w) / w.squaredNorm() : 0.0,
                                        0.0, len / vg);
          m = std::min(m, (d0 + tau * w).norm() - o.radius_m - K.body_radius_m);
        }
        return m;
      };
      if (min_clear(s.heading, reach) < C.safety_distance_m) {
        const double l1 = s.heading + 0.785, l2 = s.heading + 1.571;
        const double r1 = s.heading - 0.785, r2 = s.heading - 1.571;
        const double left = std::min(min_clear(l1, reach), min_clear(l2, reach));
        const double right = std::min(min_clear(r1, reach), min_clear(r2, reach));
        bool turn_left = left >= right;
        const double ob_pref = turn_left ? std::min(obstacle_clear(l1, reach), obstacle_clear(l2, reach))
                                         : std::min(obstacle_clear(r1, reach), obstacle_clear(r2, reach));
        const double ob_other = turn_left ? std::min(obstacle_clear(r1, reach), obstacle_clear(r2, reach))
                                          : std::min(obstacle_clear(l1, reach), obstacle_clear(l2, reach));
        const double bld_other = turn_left ? right : left;
        if (ob_pref < C.safety_distance_m && bld_other >= C.safety_distance_m && ob_other > ob_pref)
          turn_left = !turn_left;
        u = turn_left ? K.u_max_rad_s : -K.u_max_rad_s;
        guard = true;
        ++r.map_guard_steps;
      }
    }
    apply_limits(K, v, u);

    SimStep st;
    st.t = t;
    st.x = s.x;
    st.y = s.y;
    st.z = z;
    st.heading = s.heading;
    st.speed = v;
    st.turn_rate = u;
    st.mode = avoiding ? 1 : 0;
    st.map_guard = guard;
    st.sensor = sensor_status;
    st.nearest_m = nearest;
    st.battery_j = battery;
    st.sunlit = sunlit;
    r.steps.push_back(st);
    if (done) break;

    const VehicleState n = step(s, v, u, dt, K);
    r.path_length_m += (n.position() - s.position()).norm();
    s = n;
    const double p_out = veh.power_cruise_w;
    r.energy_used_j += p_out * dt;
    r.solar_gained_j += solar_w * dt;
    battery = std::min(veh.battery_capacity_j, battery + (solar_w - p_out) * dt);
    r.battery_min_j = std::min(r.battery_min_j, battery);
  }
  r.time_s = t;
  r.battery_final_j = battery;
  r.wall_time_s = seconds_since(wall0);
  r.velocity_error_rms_mps = verr_n ? std::sqrt(verr2 / double(verr_n)) : 0.0;
  for (auto& tl : track_log)
    if (tl.size() >= 2) r.tracks.push_back(std::move(tl));
  if (!std::isfinite(r.min_obstacle_distance_m)) r.min_obstacle_distance_m = -1;
  return r;
}

std::string SimResult::summary_json(const std::string& scenario) const {
  nlohmann::json j;
  j["scenario"] = scenario;
  j["mode"] = to_string(mode);
  j["outcome"] = to_string(outcome);
  j["reason"] = reason;
  j["reached_goal"] = reached_goal;
  j["collisions"] = collisions;
  j["min_clearance_m"] = std::isfinite(min_clearance_m) ? min_clearance_m : -1.0;
  j["min_obstacle_distance_m"] = min_obstacle_distance_m;
  j["time_s"] = time_s;
  j["path_length_m"] = path_length_m;
  j["energy_used_j"] = energy_used_j;
  j["solar_gained_j"] = solar_gained_j;
  j["battery_final_j"] = battery_final_j;
  j["battery_min_j"] = battery_min_j;
  j["replans"] = replans;
  j["map_guard_steps"] = map_guard_steps;
  j["time_outside_map_s"] = steps_outside_map * (steps.size() > 1 ? steps[1].t - steps[0].t : 0.0);
  j["avoidance_switches"] = avoidance_switches;
  j["velocity_error_rms_mps"] = velocity_error_rms_mps;
  j["velocity_error_max_mps"] = velocity_error_max_mps;
  j["frames"] = frames;
  j["plan_time_s"] = plan_time_s;
  j["wall_time_s"] = wall_time_s;
  j["realtime_factor"] = wall_time_s > 0 ? time_s / wall_time_s : 0.0;
  return j.dump(2);
}

}  // namespace helio::avoidance
