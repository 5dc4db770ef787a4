#include "helio/avoidance/control.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace helio::avoidance {

double pure_pursuit_curvature(const VehicleState& s, const Eigen::Vector2d& target) {
  const Eigen::Vector2d d = target - s.position();
  const double l = d.norm();
  if (l < 1e-9) return 0.0;
  const double alpha = wrap_angle(std::atan2(d.y(), d.x()) - s.heading);
  return 2.0 * std::sin(alpha) / l;
}

PathProgress closest_on_path(const std::vector<Eigen::Vector2d>& path, const Eigen::Vector2d& p,
                             std::size_t from_segment) {
  PathProgress best;
  best.distance_m = std::numeric_limits<double>::infinity();
  if (path.empty()) return best;
  if (path.size() == 1) {
    best.distance_m = (p - path[0]).norm();
    return best;
  }
  double along = 0;
  for (std::size_t i = 0; i + 1 < path.size(); ++i) {
    const Eigen::Vector2d a = path[i], ab = path[i + 1] - path[i];
    const double len2 = ab.squaredNorm(), len = std::sqrt(len2);
    if (i >= from_segment) {
      const double u = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
      const double dist = (a + u * ab - p).norm();
      if (dist < best.distance_m) best = {i, along + u * len, dist};
    }
    along += len;
  }
  return best;
}

Eigen::Vector2d point_along(const std::vector<Eigen::Vector2d>& path, double along_m) {
  if (path.empty()) return Eigen::Vector2d::Zero();
  double s = std::max(0.0, along_m);
  for (std::size_t i = 0; i + 1 < path.size(); ++i) {
    const double len = (path[i + 1] - path[i]).norm();
    if (s <= len && len > 0) return path[i] + s / len * (path[i + 1] - path[i]);
    s -= len;
  }
  return path.back();
}

bool VisionCone::contains(double direction) const {
  return std::abs(wrap_angle(direction - bearing)) < half_angle;
}

VisionCone vision_cone(const Eigen::Vector2d& p, const ObstacleEstimate& o, double margin_m,
                       double alpha_safe) {
  const Eigen::Vector2d d = o.centre - p;
  const double dist = d.norm(), r = o.radius_m + margin_m;
  VisionCone c;
  c.bearing = std::atan2(d.y(), d.x());
  c.half_angle = dist <= r ? std::numbers::pi : std::asin(r / dist) + alpha_safe;
  return c;
}

ReactiveCommand reactive_command(const VehicleState& s, const ObstacleEstimate& o,
                                 const Eigen::Vector2d& sun_xy, const ControllerParams& c,
                                 const KinematicsParams& k,
                                 const std::vector<VisionCone>& blocked,
                                 const std::function<bool(double)>& direction_blocked,
                                 int keep) {
  const VisionCone cone =
      vision_cone(s.position(), o, c.safety_distance_m + k.body_radius_m, c.alpha_safe_rad);
  ReactiveCommand cmd;
  // |gamma| = v_max - V (report eq. for gamma; Savkin & Wang 2013): with |v_o| < V the
  // vehicle's velocity relative to the obstacle stays along the cone edge.
  const double g = std::max(k.v_max_mps - c.obstacle_speed_bound_mps, k.v_min_mps);
  if (cone.half_angle >= std::numbers::pi) {
    // Inside the safety circle: no cone edge exists; move straight away from the centre.
    const Eigen::Vector2d w = o.velocity + g * Eigen::Vector2d(-std::cos(cone.bearing),
                                                               -std::sin(cone.bearing));
    cmd.heading = std::atan2(w.y(), w.x());
    cmd.speed = w.norm();
    return cmd;
  }
  Eigen::Vector2d w[2];
  double eps[2], dir[2];
  for (int m = 0; m < 2; ++m) {
    // beta_1 = alpha_1 + alpha_safe (counter-clockwise edge), beta_2 = alpha_2 - alpha_safe.
    const double beta = cone.bearing + (m == 0 ? cone.half_angle : -cone.half_angle);
    w[m] = o.velocity + g * Eigen::Vector2d(std::cos(beta), std::sin(beta));
    dir[m] = std::atan2(w[m].y(), w[m].x());
    eps[m] = wrap_angle(dir[m] - s.heading);  // epsilon_m = angle(v_o + gamma_m, v)
  }
  int pick = std::abs(eps[0]) <= std::abs(eps[1]) ? 0 : 1;
  // The report's m0: the heading decides unless the two are within Theta; then the sun does.
  // The difference is taken of |epsilon| (the edges lie on both sides of the heading, so
  // epsilon_1 - epsilon_2 itself is never small).
  if (std::abs(std::abs(eps[0]) - std::abs(eps[1])) < c.theta_rad && sun_xy.norm() > 1e-9) {
    const double sun = std::atan2(sun_xy.y(), sun_xy.x());
    pick = std::abs(wrap_angle(dir[0] - sun)) <= std::abs(wrap_angle(dir[1] - sun)) ? 0 : 1;
    cmd.sun_decided = true;
  }
  if (keep == 1 || keep == 2) {
    pick = keep - 1;
    cmd.sun_decided = false;
  }
  auto is_blocked = [&](int m) {
    return std::any_of(blocked.begin(), blocked.end(),
                       [&](const VisionCone& b) { return b.contains(dir[m]); }) ||
           (direction_blocked && direction_blocked(dir[m]));
  };
  if (is_blocked(pick) && !is_blocked(1 - pick)) pick = 1 - pick;
  cmd.heading = dir[pick];
  cmd.speed = w[pick].norm();
  cmd.boundary = pick + 1;
  return cmd;
}

double sliding_mode_turn_rate(double heading, double desired, double u_max, double dt) {
  const double err = wrap_angle(desired - heading);
  if (std::abs(err) <= u_max * dt) return err / dt;
  return err > 0 ? u_max : -u_max;
}

}  // namespace helio::avoidance
