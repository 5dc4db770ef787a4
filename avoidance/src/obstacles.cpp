#include "helio/avoidance/obstacles.hpp"

#include "helio/mapping/errors.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace helio::avoidance {
namespace {

/// Length of the closed or open waypoint polyline and its vertices from start.
std::vector<Eigen::Vector3d> route(const DynamicObstacle& o) {
  std::vector<Eigen::Vector3d> r{o.start};
  r.insert(r.end(), o.waypoints.begin(), o.waypoints.end());
  if (o.loop) r.push_back(o.start);
  return r;
}

/// Position and unit direction at arc length s along the route (clamped at the end unless
/// looping).
std::pair<Eigen::Vector3d, Eigen::Vector3d> along_route(const DynamicObstacle& o, double s) {
  const auto r = route(o);
  double total = 0;
  for (std::size_t i = 1; i < r.size(); ++i) total += (r[i] - r[i - 1]).norm();
  if (total <= 0) return {o.start, Eigen::Vector3d::Zero()};
  if (o.loop) s = std::fmod(s, total);
  for (std::size_t i = 1; i < r.size(); ++i) {
    const double len = (r[i] - r[i - 1]).norm();
    if (len <= 0) continue;
    if (s <= len) {
      const Eigen::Vector3d d = (r[i] - r[i - 1]) / len;
      return {r[i - 1] + s * d, d};
    }
    s -= len;
  }
  return {r.back(), Eigen::Vector3d::Zero()};  // Stopped at the last waypoint.
}

}  // namespace

Eigen::Vector3d DynamicObstacle::centre(double t) const {
  switch (motion) {
    case ObstacleMotion::Static:
      return start;
    case ObstacleMotion::ConstantVelocity:
      return start + velocity * t;
    case ObstacleMotion::Waypoints:
      return along_route(*this, speed_mps * std::max(0.0, t)).first;
  }
  return start;
}

Eigen::Vector3d DynamicObstacle::velocity_at(double t) const {
  switch (motion) {
    case ObstacleMotion::Static:
      return Eigen::Vector3d::Zero();
    case ObstacleMotion::ConstantVelocity:
      return velocity;
    case ObstacleMotion::Waypoints:
      return speed_mps * along_route(*this, speed_mps * std::max(0.0, t)).second;
  }
  return Eigen::Vector3d::Zero();
}

double DynamicObstacle::distance(const Eigen::Vector3d& p, double t) const {
  const Eigen::Vector3d d = p - centre(t);
  if (shape == ObstacleShape::Sphere) return d.norm() - radius_m;
  // Signed distance to a box.
  const Eigen::Vector3d q = d.cwiseAbs() - half_extents;
  return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
}

double DynamicObstacle::bounding_radius() const {
  return shape == ObstacleShape::Sphere ? radius_m : half_extents.norm();
}

std::optional<double> DynamicObstacle::ray_hit(const Eigen::Vector3d& origin,
                                               const Eigen::Vector3d& dir, double max_s,
                                               double t) const {
  const Eigen::Vector3d c = centre(t);
  if (shape == ObstacleShape::Sphere) return ray_sphere(origin, dir, c, radius_m, max_s);
  return ray_box(origin, dir, Eigen::AlignedBox3d(c - half_extents, c + half_extents), max_s);
}

void DynamicObstacle::validate(const std::string& where) const {
  auto bad = [&](const std::string& what) { throw RangeError(where + ": " + what); };
  if (shape == ObstacleShape::Sphere && !(radius_m > 0 && std::isfinite(radius_m)))
    bad("radius_m must be > 0");
  if (shape == ObstacleShape::Box && !(half_extents.minCoeff() > 0 && half_extents.allFinite()))
    bad("size must be > 0 in every axis");
  if (!start.allFinite()) bad("start must be finite");
  if (!velocity.allFinite()) bad("velocity must be finite");
  if (motion == ObstacleMotion::Waypoints) {
    if (waypoints.empty()) bad("waypoints must not be empty");
    if (!(speed_mps > 0 && std::isfinite(speed_mps))) bad("speed_mps must be > 0");
    for (const auto& w : waypoints)
      if (!w.allFinite()) bad("waypoints must be finite");
  }
}

std::optional<double> ray_box(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                              const Eigen::AlignedBox3d& b, double max_s) {
  double t0 = 0, t1 = max_s;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(d[i]) < 1e-15) {
      if (o[i] < b.min()[i] || o[i] > b.max()[i]) return std::nullopt;
      continue;
    }
    double a = (b.min()[i] - o[i]) / d[i], c = (b.max()[i] - o[i]) / d[i];
    if (a > c) std::swap(a, c);
    t0 = std::max(t0, a);
    t1 = std::min(t1, c);
    if (t0 > t1) return std::nullopt;
  }
  return t0;
}

std::optional<double> ray_sphere(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                                 const Eigen::Vector3d& c, double r, double max_s) {
  const Eigen::Vector3d m = o - c;
  const double b = m.dot(d), cc = m.squaredNorm() - r * r;
  if (cc <= 0) return 0.0;  // Inside.
  if (b > 0) return std::nullopt;
  const double disc = b * b - cc;
  if (disc < 0) return std::nullopt;
  const double s = -b - std::sqrt(disc);
  if (s > max_s) return std::nullopt;
  return std::max(0.0, s);
}

}  // namespace helio::avoidance
