// The simulated sensor against analytic sphere and box intersections, and the CGAL mesh
// caster against brute-force ray/triangle intersection (Moller & Trumbore 1997) written here.
#include "helio/avoidance/sensor.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/mapping/units.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <optional>

namespace helio::avoidance {
namespace {

SensorParams fan(int rays, double fov_deg) {
  SensorParams p;
  p.h_rays = rays;
  p.v_rays = 1;
  p.h_fov_rad = deg_to_rad(fov_deg);
  p.range_noise_m = 0;
  p.dropout = 0;
  p.range_m = 100;
  return p;
}

TEST(Sensor, SphereHitsMatchTheAnalyticIntersection) {
  // 41 rays over 60 deg in the plane; sphere radius 5 at (30, 0, 0). A ray at azimuth a hits
  // iff the distance of the centre from it, 30 |sin a|, is <= 5 (|a| <= asin(1/6) = 9.594 deg),
  // at range 30 cos a - sqrt(25 - 900 sin^2 a).
  RangeSensor s(fan(41, 60), nullptr, 1);
  DynamicObstacle o;
  o.radius_m = 5;
  o.start = {30, 0, 0};
  const auto f = s.scan(Eigen::Vector3d::Zero(), 0, {o}, 0);
  std::size_t expected = 0;
  for (int i = 0; i < 41; ++i) {
    const double a = deg_to_rad(-30 + (i + 0.5) * 60.0 / 41);
    if (30 * std::abs(std::sin(a)) <= 5) ++expected;
  }
  EXPECT_EQ(expected, 13u);  // |a| <= 9.594 deg with a step of 1.4634 deg
  ASSERT_EQ(f.cloud.size(), expected);
  EXPECT_EQ(f.obstacle_hits, expected);
  for (const auto& q : f.cloud) {
    const Eigen::Vector3d p(q.x, q.y, q.z);
    EXPECT_NEAR((p - o.start).norm(), 5, 1e-4);
    const double a = std::atan2(p.y(), p.x());
    EXPECT_NEAR(p.norm(), 30 * std::cos(a) - std::sqrt(25 - 900 * std::sin(a) * std::sin(a)), 1e-4);
  }
}

TEST(Sensor, BoxHitsMatchTheFaceDistance) {
  // Box x in [20, 30], y in [-5, 5]: a ray at azimuth a hits the face x = 20 iff
  // 20 |tan a| <= 5, at range 20 / cos a.
  RangeSensor s(fan(61, 90), nullptr, 1);
  DynamicObstacle o;
  o.shape = ObstacleShape::Box;
  o.half_extents = {5, 5, 5};
  o.start = {25, 0, 0};
  const auto f = s.scan(Eigen::Vector3d::Zero(), 0, {o}, 0);
  std::size_t expected = 0;
  for (int i = 0; i < 61; ++i) {
    const double a = deg_to_rad(-45 + (i + 0.5) * 90.0 / 61);
    if (20 * std::abs(std::tan(a)) <= 5) ++expected;
  }
  ASSERT_EQ(f.cloud.size(), expected);
  for (const auto& q : f.cloud) {
    EXPECT_NEAR(q.x, 20, 1e-4);
    const double a = std::atan2(q.y, q.x);
    EXPECT_NEAR(std::hypot(q.x, q.y), 20 / std::cos(a), 1e-4);
  }
}

TEST(Sensor, MovingObstacleIsSeenWhereItIsAtTheFrameTime) {
  // Sphere starting at (30, -40, 0) moving north at 4 m/s is at (30, 0, 0) at t = 10 s.
  RangeSensor s(fan(41, 60), nullptr, 1);
  DynamicObstacle o;
  o.radius_m = 5;
  o.start = {30, -40, 0};
  o.motion = ObstacleMotion::ConstantVelocity;
  o.velocity = {0, 4, 0};
  EXPECT_EQ(s.scan(Eigen::Vector3d::Zero(), 0, {o}, 0).cloud.size(), 0u);
  const auto f = s.scan(Eigen::Vector3d::Zero(), 0, {o}, 10);
  EXPECT_EQ(f.cloud.size(), 13u);
  for (const auto& q : f.cloud)
    EXPECT_NEAR((Eigen::Vector3d(q.x, q.y, q.z) - Eigen::Vector3d(30, 0, 0)).norm(), 5, 1e-4);
}

TEST(Sensor, RangeLimitNoiseAndDropouts) {
  DynamicObstacle o;
  o.radius_m = 5;
  o.start = {30, 0, 0};
  auto p = fan(41, 60);
  p.range_m = 24.9;  // the nearest surface point is at 25 m
  EXPECT_EQ(RangeSensor(p, nullptr, 1).scan(Eigen::Vector3d::Zero(), 0, {o}, 0).cloud.size(), 0u);
  // 2000 rays at a wall, dropout 0.3: the returns are Binomial(2000, 0.7), mean 1400,
  // sd 20.5; +-6 sd bounds.
  SensorParams q = fan(2000, 20);
  q.dropout = 0.3;
  q.range_noise_m = 0.1;
  auto world = std::make_shared<BoxCaster>(
      std::vector<Eigen::AlignedBox3d>{
          Eigen::AlignedBox3d(Eigen::Vector3d(50, -100, -10), Eigen::Vector3d(60, 100, 10))},
      -1000);
  RangeSensor s(q, world, 7);
  const auto f = s.scan(Eigen::Vector3d::Zero(), 0, {}, 0);
  EXPECT_GT(f.cloud.size(), 1400u - 123u);
  EXPECT_LT(f.cloud.size(), 1400u + 123u);
  double mean = 0, var = 0;
  for (const auto& pt : f.cloud) mean += pt.x - 50.0;
  mean /= double(f.cloud.size());
  for (const auto& pt : f.cloud) var += (pt.x - 50.0 - mean) * (pt.x - 50.0 - mean);
  var /= double(f.cloud.size());
  // x = r cos a with |a| <= 10 deg: the x noise sd is between 0.1 cos 10 deg and 0.1.
  EXPECT_NEAR(mean, 0, 0.02);
  EXPECT_GT(std::sqrt(var), 0.08);
  EXPECT_LT(std::sqrt(var), 0.12);
  // The same seed gives the same frame.
  RangeSensor s2(q, world, 7);
  EXPECT_EQ(s2.scan(Eigen::Vector3d::Zero(), 0, {}, 0).cloud.size(), f.cloud.size());
}

/// Moller & Trumbore 1997 ("Fast, minimum storage ray-triangle intersection", J. Graphics
/// Tools 2(1)): the ray parameter s >= 0 where o + s d crosses triangle (a, b, c), or nullopt.
std::optional<double> ray_triangle(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                                   const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                   const Eigen::Vector3d& c) {
  const Eigen::Vector3d e1 = b - a, e2 = c - a, h = d.cross(e2);
  const double det = e1.dot(h);
  if (std::abs(det) < 1e-12) return std::nullopt;  // parallel to the plane
  const Eigen::Vector3d q0 = o - a;
  const double u = q0.dot(h) / det;
  if (u < 0 || u > 1) return std::nullopt;
  const Eigen::Vector3d q = q0.cross(e1);
  const double v = d.dot(q) / det;
  if (v < 0 || u + v > 1) return std::nullopt;
  const double s = e2.dot(q) / det;
  if (s < 0) return std::nullopt;
  return s;
}

TEST(Sensor, MeshCasterAgreesWithBruteForceRayTriangle) {
  // A closed box as a triangle mesh (12 triangles) cast with CGAL's AABB tree, against the
  // nearest Moller-Trumbore hit over all 12 triangles within the range. The ground (z = -100)
  // is out of reach: from z = 2 the steepest ray (15 deg down) needs 394 m.
  const Eigen::AlignedBox3d box(Eigen::Vector3d(20, -10, -5), Eigen::Vector3d(40, 15, 30));
  mapping::CityMesh m;
  for (int i = 0; i < 8; ++i)
    m.vertices.push_back(box.corner(static_cast<Eigen::AlignedBox3d::CornerType>(i)));
  // Corner bits: 1 = x max, 2 = y max, 4 = z max.
  const int faces[6][4] = {{0, 2, 6, 4}, {1, 3, 7, 5}, {0, 1, 5, 4},
                           {2, 3, 7, 6}, {0, 1, 3, 2}, {4, 5, 7, 6}};
  for (const auto& f : faces) {
    m.triangles.push_back({std::uint32_t(f[0]), std::uint32_t(f[1]), std::uint32_t(f[2])});
    m.triangles.push_back({std::uint32_t(f[0]), std::uint32_t(f[2]), std::uint32_t(f[3])});
    m.triangle_building.push_back(0);
    m.triangle_building.push_back(0);
  }
  const MeshCaster mesh(m, -100);
  const double range = 60;
  const Eigen::Vector3d origin(0, 0, 2);
  RangeSensor dirs(SensorParams{}, nullptr, 1);
  int hits = 0;
  for (const auto& d : dirs.directions(0.3)) {
    std::optional<double> truth;
    for (const auto& t : m.triangles) {
      const auto s = ray_triangle(origin, d, m.vertices[t[0]], m.vertices[t[1]], m.vertices[t[2]]);
      if (s && *s <= range && (!truth || *s < *truth)) truth = s;
    }
    const auto a = mesh.cast(origin, d, range);
    ASSERT_EQ(a.has_value(), truth.has_value()) << d.transpose();
    if (a) {
      EXPECT_NEAR(*a, *truth, 1e-9);
      ++hits;
    }
  }
  // Heading 0.3 rad: the box's near face x = 20 lies 20.9 m to 60 m ahead over most of the fan.
  EXPECT_GT(hits, 100);
}

TEST(Sensor, InvalidParametersAreRejected) {
  SensorParams p;
  p.range_m = 0;
  try {
    RangeSensor s(p, nullptr, 1);
    FAIL() << "range 0 accepted";
  } catch (const RangeError& e) {
    EXPECT_NE(std::string(e.what()).find("range_m"), std::string::npos) << e.what();
  }
  p = SensorParams{};
  p.dropout = 1.0;
  EXPECT_THROW(RangeSensor(p, nullptr, 1), RangeError);
}

}  // namespace
}  // namespace helio::avoidance
