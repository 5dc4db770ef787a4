// Unknown obstacles of a dynamic scene: spheres and axis-aligned boxes, static, moving at a
// constant velocity, or along waypoints at a constant speed. The planner never sees them; the
// vehicle perceives them only through its sensor's point clouds.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <optional>
#include <string>
#include <vector>

namespace helio::avoidance {

enum class ObstacleShape { Sphere, Box };
enum class ObstacleMotion { Static, ConstantVelocity, Waypoints };

/// One unknown obstacle. Positions are of its centre, local ENU metres.
struct DynamicObstacle {
  std::string name;
  ObstacleShape shape = ObstacleShape::Sphere;
  double radius_m = 5.0;                  ///< Sphere radius, m.
  Eigen::Vector3d half_extents{5, 5, 5};  ///< Box half sizes, m.
  ObstacleMotion motion = ObstacleMotion::Static;
  Eigen::Vector3d start = Eigen::Vector3d::Zero();     ///< Centre at t = 0.
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();  ///< ConstantVelocity, m/s.
  std::vector<Eigen::Vector3d> waypoints;              ///< Waypoints motion: after start, in order.
  double speed_mps = 0;                                ///< Waypoints motion: speed, m/s.
  bool loop = false;  ///< Waypoints: go round (back to start) forever.

  /// Centre at time t (s since departure). Waypoint obstacles stop at the last one.
  Eigen::Vector3d centre(double t) const;
  /// Velocity at time t, m/s.
  Eigen::Vector3d velocity_at(double t) const;
  /// Signed distance from p to the surface at time t (negative inside), m.
  double distance(const Eigen::Vector3d& p, double t) const;
  /// Radius of the smallest sphere about the centre holding the obstacle, m.
  double bounding_radius() const;
  /// First ray parameter s in [0, max_s] where origin + s * dir (dir unit) hits the
  /// obstacle at time t; nullopt when it misses.
  std::optional<double> ray_hit(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                                double max_s, double t) const;
  /// Throws RangeError naming `where` for non-finite or non-positive sizes and speeds.
  void validate(const std::string& where) const;
};

/// Ray versus axis-aligned box (slab test): first s in [0, max_s], nullopt on a miss.
std::optional<double> ray_box(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                              const Eigen::AlignedBox3d& box, double max_s);
/// Ray versus sphere: first s in [0, max_s], nullopt on a miss.
std::optional<double> ray_sphere(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                                 const Eigen::Vector3d& centre, double radius, double max_s);

}  // namespace helio::avoidance
