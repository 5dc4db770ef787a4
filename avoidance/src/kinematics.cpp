#include "helio/avoidance/kinematics.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace helio::avoidance {

double wrap_angle(double a) {
  a = std::remainder(a, 2 * std::numbers::pi);  // [-pi, pi]
  return a <= -std::numbers::pi ? a + 2 * std::numbers::pi : a;
}

void apply_limits(const KinematicsParams& p, double& v, double& u) {
  v = std::clamp(v, p.v_min_mps, p.v_max_mps);
  u = std::clamp(u, -p.u_max_rad_s, p.u_max_rad_s);
}

VehicleState step(const VehicleState& s, double v, double u, double dt, const KinematicsParams& p) {
  apply_limits(p, v, u);
  VehicleState n = s;
  n.speed = v;
  n.turn_rate = u;
  const double th1 = s.heading + u * dt;
  if (std::abs(u * dt) < 1e-9) {
    // Straight (the arc formula divides by u); midpoint heading keeps second order.
    const double th = s.heading + 0.5 * u * dt;
    n.x += v * dt * std::cos(th);
    n.y += v * dt * std::sin(th);
  } else {
    // Exact integral of the unicycle with constant v, u: an arc of radius v / u.
    n.x += v / u * (std::sin(th1) - std::sin(s.heading));
    n.y -= v / u * (std::cos(th1) - std::cos(s.heading));
  }
  n.heading = wrap_angle(th1);
  return n;
}

}  // namespace helio::avoidance
