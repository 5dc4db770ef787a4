// Path tracking and reactive avoidance as free functions, tested on their own.
//
// Pure pursuit (Coulter 1992, "Implementation of the Pure Pursuit Path Tracking Algorithm",
// CMU-RI-TR-92-01; report.tex "Path Tracking"): the arc through the vehicle tangent to its
// heading and through the lookahead point p* has curvature k = 2 sin(alpha) / l, alpha the
// angle from the heading to p*, l the distance to p*; the turn rate is u = v k. (The report
// writes k = L / r; the curvature of a circle of radius r is 1 / r.)
//
// Reactive avoidance after Savkin & Wang 2013 ("A simple biologically inspired algorithm for
// collision-free navigation of a unicycle-like robot in dynamic environments with moving
// obstacles", Robotica 31(6)); report.tex "Local Obstacle Avoidance Algorithm": the
// obstacle's vision cone seen from the vehicle, widened by alpha_safe on both sides, gives
// two boundary directions; the vehicle's velocity is set to v_o + gamma_m with gamma_m of
// length (v_max - V) along the chosen boundary, so that its velocity relative to the
// obstacle runs along the widened cone's edge; the heading is driven to it by the sliding-
// mode law u = +-u_max.
#pragma once

#include "helio/avoidance/kinematics.hpp"
#include "helio/avoidance/params.hpp"

#include <Eigen/Core>

#include <functional>
#include <optional>
#include <vector>

namespace helio::avoidance {

/// Pure pursuit curvature k = 2 sin(alpha) / l, 1/m, towards `target` (alpha from the
/// heading to the target, l the distance). 0 when the target is at the vehicle.
double pure_pursuit_curvature(const VehicleState& s, const Eigen::Vector2d& target);

/// Progress along a polyline: the closest point's segment index and its parameter.
struct PathProgress {
  std::size_t segment = 0;  ///< Index of the segment [i, i+1].
  double along_m = 0;       ///< Arc length from the path's start to the closest point, m.
  double distance_m = 0;    ///< Distance from the vehicle to the closest point, m.
};

/// Closest point of the polyline to p, searched among segments from `from_segment` on (so
/// the vehicle never jumps back along a path that crosses itself).
PathProgress closest_on_path(const std::vector<Eigen::Vector2d>& path, const Eigen::Vector2d& p,
                             std::size_t from_segment = 0);
/// Point L metres of arc length after `along_m` on the path (the last vertex past its end).
Eigen::Vector2d point_along(const std::vector<Eigen::Vector2d>& path, double along_m);

/// A perceived (or known) obstacle in the plane.
struct ObstacleEstimate {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();    ///< m.
  Eigen::Vector2d velocity = Eigen::Vector2d::Zero();  ///< m/s.
  double radius_m = 0;                                 ///< Bounding radius, m.
  int id = -1;
};

/// The widened vision cone of an obstacle seen from p: bearing to its centre and half-angle
/// asin((R + margin) / d) + alpha_safe (pi when p is inside R + margin).
struct VisionCone {
  double bearing = 0;     ///< rad from east.
  double half_angle = 0;  ///< rad (including alpha_safe).
  bool contains(double direction) const;
};
VisionCone vision_cone(const Eigen::Vector2d& p, const ObstacleEstimate& o, double margin_m,
                       double alpha_safe);

/// Output of the reactive law.
struct ReactiveCommand {
  double heading = 0;      ///< Desired heading, rad.
  double speed = 0;        ///< ||v_o + gamma_m||, m/s (before limits).
  int boundary = 0;        ///< m0: 1 (counter-clockwise edge) or 2 (clockwise edge).
  bool sun_decided = false;  ///< |eps_1| and |eps_2| differed by less than Theta.
};

/// The report's choice among the two edges of the widened cone of `o` (equations for beta,
/// gamma, epsilon, m0): the one whose v_o + gamma is closer to the current heading, unless
/// the two angles differ by less than Theta, then the one closer to the sun's azimuth
/// direction `sun_xy` (ignored when zero). `blocked` cones (other obstacles) veto an edge
/// whose direction lies inside them when the other edge is free; so does `direction_blocked`
/// (e.g. a known building ahead in that direction), when given. `keep` (1 or 2) holds the
/// edge chosen earlier in the same avoidance manoeuvre (Savkin & Wang 2013 choose once per
/// obstacle), unless it is blocked; 0 chooses afresh.
ReactiveCommand reactive_command(const VehicleState& s, const ObstacleEstimate& o,
                                 const Eigen::Vector2d& sun_xy, const ControllerParams& c,
                                 const KinematicsParams& k,
                                 const std::vector<VisionCone>& blocked = {},
                                 const std::function<bool(double)>& direction_blocked = {},
                                 int keep = 0);

/// Sliding-mode heading law u = u_max sign(angle from heading to desired), with the
/// discrete-time boundary layer |err| < u_max dt -> u = err / dt (no chattering at a fixed step).
double sliding_mode_turn_rate(double heading, double desired, double u_max, double dt);

}  // namespace helio::avoidance
