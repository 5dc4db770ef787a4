// Pure pursuit, the reactive law, the long-way turn and the map guard on hand-made geometry
// (hand computations in comments).
#include "helio/avoidance/control.hpp"
#include "helio/mapping/units.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <optional>

namespace helio::avoidance {
namespace {

TEST(PurePursuit, CurvatureOfTheArcThroughTheTarget) {
  VehicleState s;  // origin, heading east
  // Target (10, 10): the circle tangent to the x axis at the origin through (10, 10) has its
  // centre at (0, 10): r = 10, k = 0.1 (and 2 sin 45 deg / sqrt(200) = 0.1).
  EXPECT_NEAR(pure_pursuit_curvature(s, {10, 10}), 0.1, 1e-12);
  // Target (0, -8), straight to the right: circle centre (0, -4), r = 4, k = -0.25.
  EXPECT_NEAR(pure_pursuit_curvature(s, {0, -8}), -0.25, 1e-12);
  // Straight ahead: no turn.
  EXPECT_NEAR(pure_pursuit_curvature(s, {20, 0}), 0.0, 1e-12);
  // Heading north at (5, 5), target (5 + 6, 5 + 8): alpha measured from north towards east is
  // a right turn; circle tangent to the heading: centre (5 + r, 5) with (6 - r)^2 + 8^2 = r^2,
  // so r = 100 / 12, k = -0.12.
  VehicleState n;
  n.x = n.y = 5;
  n.heading = deg_to_rad(90);
  EXPECT_NEAR(pure_pursuit_curvature(n, {11, 13}), -0.12, 1e-12);
}

TEST(PurePursuit, ClosestPointAndLookahead) {
  const std::vector<Eigen::Vector2d> path{{0, 0}, {10, 0}, {10, 10}};
  // (12, 3) projects onto the second segment at (10, 3): distance 2, arc length 10 + 3.
  const auto pg = closest_on_path(path, {12, 3});
  EXPECT_EQ(pg.segment, 1u);
  EXPECT_NEAR(pg.distance_m, 2, 1e-12);
  EXPECT_NEAR(pg.along_m, 13, 1e-12);
  EXPECT_TRUE(point_along(path, 18).isApprox(Eigen::Vector2d(10, 8)));
  EXPECT_TRUE(point_along(path, 99).isApprox(Eigen::Vector2d(10, 10)));  // end of path
  // Searching from segment 1 on ignores the nearer first segment.
  EXPECT_EQ(closest_on_path(path, {5, 1}, 1).segment, 1u);
}

TEST(ReactiveLaw, VisionConeHalfAngle) {
  // Obstacle of radius 5 at 30 m, margin 5.5: half angle asin(10.5 / 30) + 40 deg
  // = 20.4873 + 40 = 60.4873 deg.
  ObstacleEstimate o;
  o.centre = {30, 0};
  o.radius_m = 5;
  const VisionCone c = vision_cone({0, 0}, o, 5.5, deg_to_rad(40));
  EXPECT_NEAR(c.bearing, 0, 1e-12);
  EXPECT_NEAR(rad_to_deg(c.half_angle), 60.487315, 1e-5);
  EXPECT_TRUE(c.contains(deg_to_rad(50)));
  EXPECT_FALSE(c.contains(deg_to_rad(61)));
  // Inside the safety circle every direction is in the cone.
  EXPECT_NEAR(vision_cone({25, 0}, o, 5.5, deg_to_rad(40)).half_angle, std::numbers::pi, 1e-12);
}

TEST(ReactiveLaw, SymmetricObstacleTheSunDecides) {
  // Static obstacle dead ahead: both edges at +-60.4873 deg, |eps_1| = |eps_2| < Theta apart,
  // so the sun decides: sun to the north -> the counter-clockwise edge (m = 1), sun to the
  // south -> the clockwise one; speed |gamma| = v_max - V = 20 - 8 = 12 m/s.
  ControllerParams c;
  KinematicsParams k;
  VehicleState s;
  ObstacleEstimate o;
  o.centre = {30, 0};
  o.radius_m = 5;  // margin = safety 5 + body 0.5
  const auto north = reactive_command(s, o, {0, 1}, c, k);
  EXPECT_EQ(north.boundary, 1);
  EXPECT_TRUE(north.sun_decided);
  EXPECT_NEAR(rad_to_deg(north.heading), 60.487315, 1e-5);
  EXPECT_NEAR(north.speed, 12, 1e-12);
  const auto south = reactive_command(s, o, {0.2, -1}, c, k);
  EXPECT_EQ(south.boundary, 2);
  EXPECT_NEAR(rad_to_deg(south.heading), -60.487315, 1e-5);
}

TEST(ReactiveLaw, HeadingDecidesWhenTheEdgesDifferByTheta) {
  // Obstacle at (30, -3): bearing -5.7106 deg, half angle asin(10.5 / 30.1496) + 40 deg
  // = 60.3811 deg; edges at 54.6705 and -66.0917 deg. They differ by 11.4 deg >= Theta
  // (10 deg): the edge closer to the heading (54.67 deg) wins even with the sun to the south.
  ControllerParams c;
  KinematicsParams k;
  VehicleState s;
  ObstacleEstimate o;
  o.centre = {30, -3};
  o.radius_m = 5;
  const auto cmd = reactive_command(s, o, {0, -1}, c, k);
  EXPECT_EQ(cmd.boundary, 1);
  EXPECT_FALSE(cmd.sun_decided);
  EXPECT_NEAR(rad_to_deg(cmd.heading), 54.670517, 1e-5);
}

TEST(ReactiveLaw, MovingObstacleVelocityIsAdded) {
  // Obstacle at (30, 0) moving south at 4 m/s. gamma_1 = 12 (cos, sin)(60.4873 deg)
  // = (5.91139, 10.44296); v_o + gamma_1 = (5.91139, 6.44296): heading 47.4637 deg, speed
  // 8.74393. v_o + gamma_2 = (5.91139, -14.44296): -67.7411 deg. |47.46| < |67.74| by more
  // than Theta: edge 1, whatever the sun.
  ControllerParams c;
  KinematicsParams k;
  VehicleState s;
  ObstacleEstimate o;
  o.centre = {30, 0};
  o.radius_m = 5;
  o.velocity = {0, -4};
  const auto cmd = reactive_command(s, o, {0, -1}, c, k);
  EXPECT_EQ(cmd.boundary, 1);
  EXPECT_NEAR(rad_to_deg(cmd.heading), 47.463719, 1e-5);
  EXPECT_NEAR(cmd.speed, 8.743931, 1e-5);
}

TEST(ReactiveLaw, AnotherObstacleVetoesAnEdge) {
  // Symmetric case with the sun to the north (edge 1 at +60.49 deg) but a second obstacle's
  // cone covering +60 deg: edge 2 is taken.
  ControllerParams c;
  KinematicsParams k;
  VehicleState s;
  ObstacleEstimate o;
  o.centre = {30, 0};
  o.radius_m = 5;
  VisionCone other;
  other.bearing = deg_to_rad(60);
  other.half_angle = deg_to_rad(10);
  EXPECT_EQ(reactive_command(s, o, {0, 1}, c, k, {other}).boundary, 2);
}

TEST(ReactiveLaw, SlidingModeTurnRate) {
  // |error| beyond u_max dt: full +-u_max (the report's u = -u_max tau); inside: error / dt.
  EXPECT_DOUBLE_EQ(sliding_mode_turn_rate(0, 1.0, 2.0, 0.05), 2.0);
  EXPECT_DOUBLE_EQ(sliding_mode_turn_rate(0, -1.0, 2.0, 0.05), -2.0);
  EXPECT_NEAR(sliding_mode_turn_rate(0, 0.05, 2.0, 0.05), 1.0, 1e-12);
  // Across +-pi the short way round: from 170 deg to -170 deg is +20 deg.
  EXPECT_DOUBLE_EQ(sliding_mode_turn_rate(deg_to_rad(170), deg_to_rad(-170), 2.0, 0.05), 2.0);
}

// Default kinematics: v = 12 m/s, u_max = 120 deg/s = 2 pi / 3 rad/s, so a turn at u_max is
// a circle of radius r = v / u_max = 18 / pi = 5.72958 m, and one step of dt = 0.05 s turns
// 6 deg along 0.6 m of arc.
constexpr double kDt = 0.05;
const double kTurnRadius = 18 / std::numbers::pi;

TEST(LongWayTurn, TurnClearanceSamplesTheArcAfterEveryStep) {
  // Left turn from the origin heading east: circle centre (0, r); after turning phi the
  // vehicle is at (r sin phi, r (1 - cos phi)). A static obstacle of radius 1 at the circle's
  // top (0, 2 r) is at chord 2 r sin((180 deg - phi) / 2) from it. Sweep 171 deg: samples at
  // 6, 12, ..., 174 deg; the nearest is 174 deg: 2 r sin 3 deg = 0.59974 m, minus radius
  // 1 m and body 0.5 m.
  KinematicsParams k;
  VehicleState s;
  s.speed = 12;
  ObstacleEstimate o;
  o.centre = {0, 2 * kTurnRadius};
  o.radius_m = 1;
  const double near = 2 * kTurnRadius * std::sin(deg_to_rad(3)) - 1.5;
  EXPECT_NEAR(turn_clearance(s, 12, +1, deg_to_rad(171), o, k, kDt), near, 1e-9);
  // The right turn (centre (0, -r)) through 189 deg: the point at phi is
  // (r sin phi, r (cos phi - 1)), at distance r sqrt(10 - 6 cos phi) from (0, 2 r); the
  // nearest sample is the first one, phi = 6 deg.
  const double far = kTurnRadius * std::sqrt(10 - 6 * std::cos(deg_to_rad(6))) - 1.5;
  EXPECT_NEAR(turn_clearance(s, 12, -1, deg_to_rad(189), o, k, kDt), far, 1e-9);
  // A moving obstacle: the same top point reached at the last sample (29 steps = 1.45 s)
  // by an obstacle starting 2.9 m lower and rising at 2 m/s.
  o.centre = {0, 2 * kTurnRadius - 2.9};
  o.velocity = {0, 2};
  EXPECT_NEAR(turn_clearance(s, 12, +1, deg_to_rad(171), o, k, kDt), near, 1e-9);
  EXPECT_TRUE(std::isinf(turn_clearance(s, 12, +1, 0, o, k, kDt)));
}

TEST(LongWayTurn, TakesTheLongWayWhenTheShortOneRunsThroughTheObstacle) {
  // Desired heading 171 deg (to the left). The short (left) turn passes 0.9 m inside the
  // obstacle at (0, 2 r) (previous test), below d_safe / 5 = 1 m; the long (right) turn stays
  // 10 m off: turn right at u_max.
  ControllerParams c;
  KinematicsParams k;
  VehicleState s;
  s.speed = 12;
  ObstacleEstimate o;
  o.centre = {0, 2 * kTurnRadius};
  o.radius_m = 1;
  EXPECT_DOUBLE_EQ(long_way_turn_rate(s, deg_to_rad(171), 12, o, c, k, kDt), -k.u_max_rad_s);
  // The obstacle mirrored below the vehicle: the left turn passes it at 10 m: the short way.
  o.centre = {0, -2 * kTurnRadius};
  EXPECT_DOUBLE_EQ(long_way_turn_rate(s, deg_to_rad(171), 12, o, c, k, kDt), k.u_max_rad_s);
}

TEST(LongWayTurn, TheClearanceFractionSetsTheThreshold) {
  // A point obstacle (radius 0) at (0, 2 r): the short turn's clearance is
  // 2 r sin 3 deg - 0.5 = 0.0997 m. Below 0.2 x 5 m = 1 m: the long way; below
  // 0.01 x 5 = 0.05 m it is not: the sliding-mode rate (u_max to the left).
  ControllerParams c;
  KinematicsParams k;
  VehicleState s;
  s.speed = 12;
  ObstacleEstimate o;
  o.centre = {0, 2 * kTurnRadius};
  o.radius_m = 0;
  EXPECT_DOUBLE_EQ(long_way_turn_rate(s, deg_to_rad(171), 12, o, c, k, kDt), -k.u_max_rad_s);
  c.long_way_clearance_fraction = 0.01;
  EXPECT_DOUBLE_EQ(long_way_turn_rate(s, deg_to_rad(171), 12, o, c, k, kDt), k.u_max_rad_s);
  // A heading error within one step (u_max dt = 6 deg) is the sliding surface: err / dt.
  c.long_way_clearance_fraction = 1;
  EXPECT_NEAR(long_way_turn_rate(s, deg_to_rad(3), 12, o, c, k, kDt), deg_to_rad(3) / kDt, 1e-12);
}

TEST(MapGuard, StraightClearanceIsTheClosestApproachOfTheRelativeMotion) {
  // Vehicle at the origin flying east at 10 m/s; track at (50, 20), radius 3, moving south at
  // 2 m/s. Relative position d0 = (-50, -20), relative velocity w = (10, 2): the closest
  // distance is |d0 x w| / |w| = |-100 + 200| / sqrt(104) = 9.8058 m at tau = 540 / 104 s
  // (within 100 m / 10 m/s), minus 3 m and the body 0.5 m.
  ObstacleEstimate o;
  o.centre = {50, 20};
  o.velocity = {0, -2};
  o.radius_m = 3;
  EXPECT_NEAR(straight_clearance({0, 0}, 0, 10, 100, {o}, 0.5), 100 / std::sqrt(104.0) - 3.5, 1e-9);
  // Only 20 m flown (tau <= 2 s): the closest point is the end, d0 + 2 w = (-30, -16).
  EXPECT_NEAR(straight_clearance({0, 0}, 0, 10, 20, {o}, 0.5), 34 - 3.5, 1e-9);
  EXPECT_TRUE(std::isinf(straight_clearance({0, 0}, 0, 10, 20, {}, 0.5)));
}

// The guard's reach at v = 12 m/s: 2 v / u_max + d_safe = 2 r + 5 = 16.459 m, so the probes
// sample at 1, 2, ..., 16 m.
TEST(MapGuard, TurnsToTheSideClearerOfBuildings) {
  ControllerParams c;
  KinematicsParams k;
  VehicleState s;  // origin, heading east
  // A wall at x = 15 ahead and one at y = -8 to the right: ahead the clearance falls to
  // 15 - 16 = -1 m < 5 m. Left probes: 45 deg reaches x = 16 cos 45 deg = 11.31 (3.69 m),
  // 90 deg stays 9 m off; right probes: 90 deg reaches y = -16 (-8 m). Left is clearer.
  const BuildingClearance walls = [](const Eigen::Vector2d& q) {
    return std::min(15 - q.x(), q.y() + 8);
  };
  const auto u = map_guard_turn_rate(s, 12, walls, {}, c, k);
  ASSERT_TRUE(u.has_value());
  EXPECT_DOUBLE_EQ(*u, k.u_max_rad_s);
  // Mirrored (the side wall at y = +8): turn right.
  const BuildingClearance mirrored = [](const Eigen::Vector2d& q) {
    return std::min(15 - q.x(), 8 - q.y());
  };
  EXPECT_DOUBLE_EQ(*map_guard_turn_rate(s, 12, mirrored, {}, c, k), -k.u_max_rad_s);
}

TEST(MapGuard, FiresOnlyWithinTheTurningDistance) {
  ControllerParams c;
  KinematicsParams k;
  VehicleState s;
  auto wall_at = [](double x) {
    return BuildingClearance([x](const Eigen::Vector2d& q) { return x - q.x(); });
  };
  // v = 12: reach 16.46 m, last probe at 16 m. A wall at 30 m: clearance >= 14 m: no guard;
  // at 20 m: 4 m < 5 m: the guard turns.
  EXPECT_FALSE(map_guard_turn_rate(s, 12, wall_at(30), {}, c, k).has_value());
  EXPECT_TRUE(map_guard_turn_rate(s, 12, wall_at(20), {}, c, k).has_value());
  // v = 2 (v_min): reach 2 x 2 / u_max + 5 = 6.91 m, probes to 6 m. A wall at 12 m stays
  // 6 m off: no guard; at 10 m: 4 m: the guard. (Below v_min the speed counts as v_min.)
  EXPECT_FALSE(map_guard_turn_rate(s, 2, wall_at(12), {}, c, k).has_value());
  EXPECT_TRUE(map_guard_turn_rate(s, 2, wall_at(10), {}, c, k).has_value());
  // Below v_min the speed counts as v_min: at 0.5 m/s the reach would be 5.48 m (probes to
  // 5 m, the wall at 10 m stays 5 m off), with v_min it is 6.91 m: the guard turns.
  EXPECT_TRUE(map_guard_turn_rate(s, 0.5, wall_at(10), {}, c, k).has_value());
  // Probe spacing, with d_safe = 0 (reach 2 r = 11.46 m): a 1 m thin slab x in [9.5, 10.5]
  // (clearance |x - 10| - 0.5). 1 m probes hit it at 10 m (-0.5 < 0); 4 m probes (4, 8 m)
  // see 5.5 m and 1.5 m: no guard.
  c.safety_distance_m = 0;
  const BuildingClearance slab = [](const Eigen::Vector2d& q) {
    return std::abs(q.x() - 10) - 0.5;
  };
  EXPECT_TRUE(map_guard_turn_rate(s, 12, slab, {}, c, k).has_value());
  c.guard_probe_step_m = 4;
  EXPECT_FALSE(map_guard_turn_rate(s, 12, slab, {}, c, k).has_value());
}

TEST(MapGuard, ATrackOnTheClearerSideSendsItToTheOtherUnlessBuildingsForbid) {
  ControllerParams c;
  KinematicsParams k;
  VehicleState s;
  // A round building of radius 3 at (14, -0.5): ahead the clearance is 0.5 - 3 < 0. The
  // 45 deg probes pass its centre at perpendicular distances 14.5 sin 45 deg = 10.25 m (left)
  // and 13.5 sin 45 deg = 9.55 m (right), i.e. 7.25 m and 6.55 m from its surface; the 90 deg
  // probes stay about 11 m off. Left is clearer; both sides are clear by d_safe = 5 m.
  const BuildingClearance tower = [](const Eigen::Vector2d& q) {
    return (q - Eigen::Vector2d(14, -0.5)).norm() - 3;
  };
  EXPECT_DOUBLE_EQ(*map_guard_turn_rate(s, 12, tower, {}, c, k), k.u_max_rad_s);
  // A static track of radius 2 at (5, 8): flying 45 deg left at 12 m/s passes its centre at
  // |d0 x w| / |w| = |(-5, -8) x (1, 1)| / sqrt 2 = 3 / sqrt 2 = 2.12 m (-0.38 m from its
  // surface with the body), below d_safe; the right probes move away from it (closest at the
  // start, |(5, 8)| - 2.5 = 6.93 m): the guard turns right.
  ObstacleEstimate o;
  o.centre = {5, 8};
  o.radius_m = 2;
  EXPECT_NEAR(straight_clearance({0, 0}, deg_to_rad(45), 12, 16.46, {o}, 0.5),
              3 * std::sqrt(0.5) - 2.5, 1e-9);
  EXPECT_DOUBLE_EQ(*map_guard_turn_rate(s, 12, tower, {o}, c, k), -k.u_max_rad_s);
  // With the walls of TurnsToTheSideClearerOfBuildings the right side is 8 m inside a wall:
  // buildings keep priority, the guard turns left into the track's side.
  const BuildingClearance walls = [](const Eigen::Vector2d& q) {
    return std::min(15 - q.x(), q.y() + 8);
  };
  EXPECT_DOUBLE_EQ(*map_guard_turn_rate(s, 12, walls, {o}, c, k), k.u_max_rad_s);
}

TEST(SwitchingLaws, CourseClearTestsTheRelativeVelocityAgainstTheCone) {
  // Static obstacle radius 5 at (30, 0), margin 5.5, alpha 20 deg: cone half angle
  // asin(10.5 / 30) + 20 deg = 40.49 deg. Heading east runs into it; heading 45 deg is clear.
  ObstacleEstimate o;
  o.centre = {30, 0};
  o.radius_m = 5;
  EXPECT_FALSE(course_clear({0, 0}, 0, 12, {o}, 5.5, deg_to_rad(20)));
  EXPECT_TRUE(course_clear({0, 0}, deg_to_rad(45), 12, {o}, 5.5, deg_to_rad(20)));
  // The obstacle moving north at 12 m/s: flying 45 deg at 12 m/s the relative velocity is
  // (8.485, -3.515), at -22.5 deg: inside the cone.
  o.velocity = {0, 12};
  EXPECT_FALSE(course_clear({0, 0}, deg_to_rad(45), 12, {o}, 5.5, deg_to_rad(20)));
  EXPECT_TRUE(course_clear({0, 0}, 0, 12, {}, 5.5, deg_to_rad(20)));
}

}  // namespace
}  // namespace helio::avoidance
