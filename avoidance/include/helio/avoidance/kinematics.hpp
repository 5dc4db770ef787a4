// The vehicle model of the report (report.tex, "UAV System Model"): a unicycle at fixed
// altitude, x' = v cos(theta), y' = v sin(theta), theta' = u, with v in [v_min, v_max] and
// |u| <= u_max. Heading theta is measured from the x axis (east) counter-clockwise.
#pragma once

#include "helio/avoidance/params.hpp"

#include <Eigen/Core>

namespace helio::avoidance {

/// Planar state of the vehicle (the altitude is fixed, KinematicsParams::altitude_m).
struct VehicleState {
  double x = 0, y = 0;   ///< Local ENU metres.
  double heading = 0;    ///< theta, rad from east, counter-clockwise.
  double speed = 0;      ///< v, m/s (last commanded, after limits).
  double turn_rate = 0;  ///< u, rad/s (last commanded, after limits).
  Eigen::Vector2d position() const { return {x, y}; }
};

/// Wraps an angle to (-pi, pi].
double wrap_angle(double a);

/// Clamps v to [v_min, v_max] and u to [-u_max, u_max].
void apply_limits(const KinematicsParams& p, double& v, double& u);

/// Integrates the unicycle exactly for dt with constant v and u (a circular arc of radius
/// v/|u|, a straight segment when u = 0). v and u are limited first; the result stores them.
VehicleState step(const VehicleState& s, double v, double u, double dt, const KinematicsParams& p);

}  // namespace helio::avoidance
