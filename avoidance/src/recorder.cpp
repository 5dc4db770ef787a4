#include "recorder.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace helio::avoidance {
namespace {

/// Distance from p (inside the map, free) to the nearest building or the ground, m.
/// Environment::clearance also measures to the faces of the mapped box, which are no
/// obstacles: a vehicle leaving the map crossed them and was counted as colliding. Prism
/// scenes: the prisms and the ground exactly; other worlds: the clearance, floored at
/// `floor_m` (no collision) when the nearest box face (sides, top) is at least as close (a
/// building behind that face cannot be told apart through the interface).
double building_distance(const planning::ScenarioWorld& world, const Eigen::Vector3d& p,
                         double floor_m) {
  const shadow::Environment& env = *world.env;
  const Eigen::AlignedBox3d& b = env.bounds();
  if (world.prisms) {
    double d = p.z() - b.min().z();
    for (const auto& q : world.prisms->prisms)
      d = std::min(d, std::sqrt(q.squaredExteriorDistance(p)));
    return d;
  }
  const double c = env.clearance(p);
  const double face = std::min({p.x() - b.min().x(), b.max().x() - p.x(), p.y() - b.min().y(),
                                b.max().y() - p.y(), b.max().z() - p.z()});
  return c >= face - 1e-9 ? std::max(c, floor_m) : c;
}

}  // namespace

Recorder::Recorder(const DynamicScenario& sc, const planning::ScenarioWorld& world, SimResult& r)
    : sc_(sc), world_(world), r_(r) {
  for (const auto& o : sc.obstacles) r_.obstacles.push_back({o.name, o.bounding_radius(), {}});
  r_.min_clearance_m = r_.min_obstacle_distance_m = std::numeric_limits<double>::infinity();
}

double Recorder::truth(const Eigen::Vector3d& p, double t) {
  const double body = sc_.kinematics.body_radius_m;
  const shadow::Environment& env = *world_.env;
  double d_obs = std::numeric_limits<double>::infinity();
  for (const auto& o : sc_.obstacles) d_obs = std::min(d_obs, o.distance(p, t) - body);
  // Where the map knows nothing (outside it) there is no building to hit: a step there is
  // logged, not counted as a collision.
  const shadow::Occupancy state = env.occupancy(p);
  if (state == shadow::Occupancy::unknown) ++r_.steps_outside_map;
  const double d_bld = state == shadow::Occupancy::unknown ? std::numeric_limits<double>::infinity()
                       : state == shadow::Occupancy::occupied
                           ? -body
                           : building_distance(world_, p, body) - body;
  const double nearest = std::min(d_obs, d_bld);
  r_.min_clearance_m = std::min(r_.min_clearance_m, nearest);
  r_.min_obstacle_distance_m = std::min(r_.min_obstacle_distance_m, d_obs);
  const bool now_inside = d_obs < 0 || d_bld < 0;
  if (now_inside && !inside_) ++r_.collisions;
  inside_ = now_inside;
  return nearest;
}

void Recorder::frame(const Tracker& tracker, double t) {
  ++r_.frames;
  for (const auto& tr : tracker.tracks()) {
    if (tr.id >= int(track_log_.size())) track_log_.resize(std::size_t(tr.id) + 1);
    if (tr.last_seen_s == t) track_log_[std::size_t(tr.id)].push_back(tr.x.head<2>());
    // Velocity error of confirmed tracks against the obstacle they lie on (truth).
    if (tr.hits < sc_.sim.velocity_error_min_hits || tr.last_seen_s != t) continue;
    for (const auto& o : sc_.obstacles) {
      if ((o.centre(t).head<2>() - tr.x.head<2>()).norm() >
          o.bounding_radius() + sc_.sim.velocity_error_gate_m)
        continue;
      const double e = (tr.x.tail<2>() - o.velocity_at(t).head<2>()).norm();
      verr2_ += e * e;
      ++verr_n_;
      r_.velocity_error_max_mps = std::max(r_.velocity_error_max_mps, e);
      break;
    }
  }
  for (std::size_t i = 0; i < sc_.obstacles.size(); ++i)
    r_.obstacles[i].truth.push_back(sc_.obstacles[i].centre(t).head<2>());
}

void Recorder::finish() {
  r_.velocity_error_rms_mps = verr_n_ ? std::sqrt(verr2_ / double(verr_n_)) : 0.0;
  for (auto& tl : track_log_)
    if (tl.size() >= 2) r_.tracks.push_back(std::move(tl));
  if (!std::isfinite(r_.min_obstacle_distance_m)) r_.min_obstacle_distance_m = -1;
}

}  // namespace helio::avoidance
