// One control step on its own: state and perception in, command out (hand computations in
// comments). The laws inside are tested in test_control.cpp; here their composition.
#include "helio/avoidance/controller.hpp"
#include "helio/mapping/units.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace helio::avoidance {
namespace {

Controller make(SimMode mode, std::vector<Eigen::Vector2d> path, const Eigen::Vector2d& goal) {
  return Controller(mode, ControllerParams{}, KinematicsParams{}, 0.05, std::move(path), goal,
                    nullptr, planning::PlanRequest{});
}

VehicleState at_origin_heading_east() {
  VehicleState s;
  s.speed = 12;
  return s;
}

TEST(Controller, PurePursuitTowardsTheGoalPulledInToTheLookahead) {
  // Reactive mode, nothing perceived, goal (100, 100): p* is the goal, farther than L = 20 m,
  // so the aim is 20 m along the line of sight at 45 deg: k = 2 sin 45 deg / 20 = 0.070711 /m,
  // u = v k = 12 x 0.070711 = 0.848528 rad/s (below u_max), v = 12 m/s.
  Controller c = make(SimMode::Reactive, {}, {100, 100});
  const ControlCommand cmd = c.step(at_origin_heading_east(), ControlInput{});
  EXPECT_NEAR(cmd.turn_rate_rad_s, 12 * 2 * std::sin(deg_to_rad(45)) / 20, 1e-12);
  EXPECT_DOUBLE_EQ(cmd.speed_mps, 12);
  EXPECT_FALSE(cmd.avoiding);
  EXPECT_FALSE(cmd.started_avoiding);
}

ControlInput static_track_ahead() {
  // A static track of radius 3 at (20, 0), its surface 17 m from the vehicle: within
  // D = 25 m, on the course. Sun to the north.
  ControlInput in;
  ObstacleEstimate o;
  o.centre = {20, 0};
  o.radius_m = 3;
  o.id = 1;
  in.tracks = {o};
  in.sun_xy = {0, 1};
  return in;
}

TEST(Controller, GlobalModeIgnoresWhatItPerceives) {
  // Straight plan along the x axis, an obstacle dead ahead: global keeps tracking (u = 0).
  Controller c = make(SimMode::Global, {{0, 0}, {200, 0}}, {200, 0});
  const ControlCommand cmd = c.step(at_origin_heading_east(), static_track_ahead());
  EXPECT_DOUBLE_EQ(cmd.turn_rate_rad_s, 0);
  EXPECT_DOUBLE_EQ(cmd.speed_mps, 12);
  EXPECT_FALSE(cmd.avoiding);
}

TEST(Controller, SwitchingLawOneThenTheReactiveLawThenLawTwo) {
  // Same scene, reactive mode on the same straight course. Law 1: the obstacle is within D
  // and the course runs into it -> avoiding. The cone's edges lie at +-(asin((3 + 5.5) / 20)
  // + 40 deg) = +-65.15 deg, symmetric about the heading, so the sun (north) picks the
  // counter-clockwise edge; the heading error 65 deg exceeds u_max dt = 6 deg and the left turn
  // stays clear of the obstacle (no long way): u = +u_max; speed |gamma| = v_max - V = 12 m/s.
  Controller c = make(SimMode::Reactive, {}, {200, 0});
  const VehicleState s = at_origin_heading_east();
  const ControlCommand a = c.step(s, static_track_ahead());
  EXPECT_TRUE(a.started_avoiding);
  EXPECT_TRUE(a.avoiding);
  EXPECT_DOUBLE_EQ(a.turn_rate_rad_s, KinematicsParams{}.u_max_rad_s);
  EXPECT_NEAR(a.speed_mps, 12, 1e-12);
  // Still in the manoeuvre the next step: law 1 does not fire again.
  const ControlCommand b = c.step(s, static_track_ahead());
  EXPECT_FALSE(b.started_avoiding);
  EXPECT_TRUE(b.avoiding);
  // Law 2: nothing within D any more -> tracking again (pure pursuit straight on: u = 0).
  const ControlCommand d = c.step(s, ControlInput{});
  EXPECT_FALSE(d.avoiding);
  EXPECT_DOUBLE_EQ(d.turn_rate_rad_s, 0);
}

TEST(Controller, AnObstacleBesideTheCourseDoesNotDivert) {
  // A track 20 m to the side (at (10, 20), radius 3: 19.4 m from the vehicle, within D) seen
  // at bearing 63.4 deg: law 1 tests the course's relative velocity against the cone widened
  // by alpha_safe / 2 = 20 deg: half angle asin(8.5 / 22.36) + 20 deg = 42.3 deg < 63.4 deg.
  Controller c = make(SimMode::Reactive, {}, {200, 0});
  ControlInput in;
  ObstacleEstimate o;
  o.centre = {10, 20};
  o.radius_m = 3;
  in.tracks = {o};
  const ControlCommand cmd = c.step(at_origin_heading_east(), in);
  EXPECT_FALSE(cmd.avoiding);
  EXPECT_DOUBLE_EQ(cmd.turn_rate_rad_s, 0);
}

}  // namespace
}  // namespace helio::avoidance
