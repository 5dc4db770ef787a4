// ExactShadow against hand computations and an independent ray/box slab test.
#include "helio/mapping/errors.hpp"
#include "helio/mapping/units.hpp"
#include "helio/shadow/exact_shadow.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>

namespace helio::shadow {
namespace {

using Eigen::Vector3d;

/// Appends a closed axis-aligned box (12 triangles, outward counter-clockwise) to `mesh`.
void add_box(mapping::CityMesh& mesh, const Vector3d& lo, const Vector3d& hi,
             std::uint32_t building) {
  const auto base = static_cast<std::uint32_t>(mesh.vertices.size());
  for (int i = 0; i < 8; ++i) {
    mesh.vertices.emplace_back((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(),
                               (i & 4) ? hi.z() : lo.z());
  }
  const std::uint32_t f[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                                  {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (const auto& t : f) {
    mesh.triangles.push_back({base + t[0], base + t[1], base + t[2]});
    mesh.triangle_building.push_back(building);
  }
}

/// Sun direction from azimuth (from north, eastward) and elevation, degrees.
Vector3d sun_dir(double az_deg, double el_deg) {
  const double az = deg_to_rad(az_deg), el = deg_to_rad(el_deg);
  return {std::sin(az) * std::cos(el), std::cos(az) * std::cos(el), std::sin(el)};
}

/// Independent truth: slab test of the ray p + t s (t >= 0) against a closed box. Returns
/// the entry/exit parameters; `margin` is the smallest distance of any slab boundary
/// crossing from the decision (to skip near-tangent cases).
bool ray_hits_box(const Vector3d& p, const Vector3d& s, const Vector3d& lo, const Vector3d& hi,
                  double& margin) {
  double t0 = 0, t1 = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (std::abs(s[a]) < 1e-12) {
      if (p[a] < lo[a] || p[a] > hi[a]) {
        margin = std::min(std::abs(p[a] - lo[a]), std::abs(p[a] - hi[a]));
        return false;
      }
      continue;
    }
    double ta = (lo[a] - p[a]) / s[a], tb = (hi[a] - p[a]) / s[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  margin = std::abs(t1 - t0);
  return t0 <= t1;
}

TEST(ExactShadow, BoxSunFromSouthAt45Degrees) {
  // Box 10 x 10 x 20 m: x in [0, 10], y in [0.25, 10.25]. Sun due south at 45 deg: a ray from
  // (x, y, h) north of the box rises 1 m per metre travelled south, so it meets the north wall
  // (y = 10.25) at height h + (y - 10.25): shaded iff that is <= 20, i.e. the shadow at height
  // h reaches 20 - h metres north of the wall.
  mapping::CityMesh mesh;
  add_box(mesh, {0, 0.25, 0}, {10, 10.25, 20}, 7);
  const ExactShadow exact(mesh);
  const Vector3d s = sun_dir(180, 45);
  EXPECT_EQ(exact.triangle_count(), 12u);
  EXPECT_TRUE(exact.shaded({5, 20, 0.5}, s));       // 9.75 m north, meets the wall at 10.25 m
  EXPECT_TRUE(exact.shaded({5, 29.5, 0.5}, s));     // 19.25 m north: meets the wall at 19.75 m
  EXPECT_FALSE(exact.shaded({5, 30.5, 0.5}, s));    // 20.25 m north: passes 0.75 m above
  EXPECT_TRUE(exact.shaded({5, 15.25, 14.5}, s));   // 5 m north at 14.5 m: meets at 19.5 m
  EXPECT_FALSE(exact.shaded({5, 15.25, 15.5}, s));  // meets the wall plane at 20.5 m
  EXPECT_FALSE(exact.shaded({5, -1, 1}, s));        // south of the box, facing the sun
  EXPECT_FALSE(exact.shaded({11, 20, 0.5}, s));     // beside the shadow (east of the box)
  EXPECT_FALSE(exact.shaded({5, 5, 21}, s));        // above the roof
  EXPECT_TRUE(exact.shaded({5, 5, 10}, s));         // inside: the ray leaves through a wall
  ASSERT_TRUE(exact.first_blocker({5, 20, 0.5}, s).has_value());
  EXPECT_EQ(*exact.first_blocker({5, 20, 0.5}, s), 7u);
  EXPECT_FALSE(exact.first_blocker({5, 30.5, 0.5}, s).has_value());
}

TEST(ExactShadow, SurfacePointsUseTheRayOffset) {
  mapping::CityMesh mesh;
  add_box(mesh, {0, 0.25, 0}, {10, 10.25, 20}, 0);
  const ExactShadow exact(mesh);
  const Vector3d s = sun_dir(180, 45);
  EXPECT_FALSE(exact.shaded({5, 5, 20}, s));    // on the roof: nothing above
  EXPECT_FALSE(exact.shaded({5, 0.25, 5}, s));  // on the south wall, which faces the sun
  EXPECT_TRUE(exact.shaded({5, 10.25, 5}, s));  // on the north wall: the ray enters the box
}

TEST(ExactShadow, SunBelowHorizonShadesEverything) {
  mapping::CityMesh mesh;
  add_box(mesh, {0, 0, 0}, {1, 1, 1}, 0);
  const ExactShadow exact(mesh);
  for (const Vector3d& s : {sun_dir(90, -5), sun_dir(0, 0)}) {
    EXPECT_TRUE(exact.shaded({100, 100, 500}, s));
    EXPECT_FALSE(exact.first_blocker({100, 100, 500}, s).has_value());
  }
  const ExactShadow empty(mapping::CityMesh{});
  EXPECT_TRUE(empty.shaded({0, 0, 0}, sun_dir(0, -1)));
  EXPECT_FALSE(empty.shaded({0, 0, 0}, sun_dir(0, 30)));
}

TEST(ExactShadow, FirstBlockerIsTheNearestBuilding) {
  // Two boxes in a row south of the point; the sun low in the south: both are on the ray,
  // the nearer (building 2, y in [10, 12]) must be reported, not the farther (building 1).
  mapping::CityMesh mesh;
  add_box(mesh, {0, 0, 0}, {10, 2, 30}, 1);
  add_box(mesh, {0, 10, 0}, {10, 12, 30}, 2);
  const ExactShadow exact(mesh);
  const Vector3d s = sun_dir(180, 10);
  ASSERT_TRUE(exact.first_blocker({5, 20, 1}, s).has_value());
  EXPECT_EQ(*exact.first_blocker({5, 20, 1}, s), 2u);
  ASSERT_TRUE(exact.first_blocker({5, 8, 1}, s).has_value());
  EXPECT_EQ(*exact.first_blocker({5, 8, 1}, s), 1u);
}

TEST(ExactShadow, AgreesWithSlabTestOnRandomBoxes) {
  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<double> U(0, 1);
  for (int scene = 0; scene < 5; ++scene) {
    mapping::CityMesh mesh;
    std::vector<std::pair<Vector3d, Vector3d>> boxes;
    for (int b = 0; b < 8; ++b) {
      const Vector3d lo(U(rng) * 80, U(rng) * 80, 0);
      const Vector3d hi = lo + Vector3d(2 + U(rng) * 15, 2 + U(rng) * 15, 3 + U(rng) * 40);
      boxes.emplace_back(lo, hi);
      add_box(mesh, lo, hi, static_cast<std::uint32_t>(b));
    }
    const ExactShadow exact(mesh);
    const Vector3d s = sun_dir(U(rng) * 360, 5 + U(rng) * 80);
    std::vector<Vector3d> pts;
    std::vector<int> truth;
    for (int i = 0; i < 4000; ++i) {
      const Vector3d p(U(rng) * 100 - 10, U(rng) * 100 - 10, U(rng) * 50);
      bool hit = false, clear = true;
      for (const auto& [lo, hi] : boxes) {
        double margin;
        const bool h = ray_hits_box(p + kShadowRayOffsetM * s, s, lo, hi, margin);
        hit = hit || h;
        if (margin < 1e-6) clear = false;
      }
      if (!clear) continue;
      pts.push_back(p);
      truth.push_back(hit ? 1 : 0);
    }
    ASSERT_GT(pts.size(), 3500u);
    const auto batch = exact.shaded_batch(pts, s);
    for (std::size_t i = 0; i < pts.size(); ++i) {
      ASSERT_EQ(batch[i], truth[i]) << "scene " << scene << " point " << pts[i].transpose();
      ASSERT_EQ(exact.shaded(pts[i], s), truth[i] == 1);
    }
  }
}

/// Independent truth for first_hit: entry parameter of the ray o + t d (t >= 0) into a box,
/// or infinity; `margin` as in ray_hits_box (distance of the decision from a tangent case).
double slab_entry(const Vector3d& o, const Vector3d& d, const Vector3d& lo, const Vector3d& hi,
                  double& margin) {
  double t0 = 0, t1 = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    double ta = (lo[a] - o[a]) / d[a], tb = (hi[a] - o[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  margin = std::abs(t1 - t0);
  return t0 <= t1 ? t0 : std::numeric_limits<double>::infinity();
}

TEST(ExactShadow, FirstHitIsTheNearestSlabEntry) {
  std::mt19937_64 rng(777);
  std::uniform_real_distribution<double> U(0, 1);
  mapping::CityMesh mesh;
  std::vector<std::pair<Vector3d, Vector3d>> boxes;
  for (int b = 0; b < 10; ++b) {
    const Vector3d lo(U(rng) * 80, U(rng) * 80, 0);
    const Vector3d hi = lo + Vector3d(2 + U(rng) * 15, 2 + U(rng) * 15, 3 + U(rng) * 40);
    boxes.emplace_back(lo, hi);
    add_box(mesh, lo, hi, static_cast<std::uint32_t>(b));
  }
  const ExactShadow exact(mesh);
  int hits = 0, checked = 0;
  for (int i = 0; i < 3000; ++i) {
    const Vector3d o(U(rng) * 120 - 20, U(rng) * 120 - 20, U(rng) * 50);
    Vector3d d(U(rng) - 0.5, U(rng) - 0.5, U(rng) - 0.6);
    d.normalize();
    const double reach = i % 2 ? 40.0 : std::numeric_limits<double>::infinity();
    double best = std::numeric_limits<double>::infinity(), second = best;
    int which = -1;
    bool clear = true, inside = false;
    for (std::size_t b = 0; b < boxes.size(); ++b) {
      const auto& [lo, hi] = boxes[b];
      inside = inside || ((o.array() > lo.array()).all() && (o.array() < hi.array()).all());
      double margin;
      const double t = slab_entry(o, d, lo, hi, margin);
      if (margin < 1e-6) clear = false;
      if (t < best) {
        second = best;
        best = t;
        which = int(b);
      } else {
        second = std::min(second, t);
      }
    }
    // Skip origins inside a box, near-tangent rays, two boxes entered at about the same
    // distance (the building would be ambiguous) and entries at about the reach.
    if (inside || !clear || (std::isfinite(best) && second - best < 1e-6) ||
        std::abs(best - reach) < 1e-6)
      continue;
    ++checked;
    const auto hit = exact.first_hit(o, 3.0 * d, reach);  // any length of direction
    if (!std::isfinite(best) || best > reach) {
      EXPECT_FALSE(hit) << i;
      continue;
    }
    ASSERT_TRUE(hit) << i << ": entry at " << best << " m";
    ++hits;
    EXPECT_NEAR(hit->distance_m, best, 1e-9 * (1 + best)) << i;
    EXPECT_LT((hit->point - (o + best * d)).norm(), 1e-8 * (1 + best)) << i;
    EXPECT_EQ(hit->building, std::uint32_t(which)) << i;
  }
  EXPECT_GT(checked, 2000);
  EXPECT_GT(hits, 150);
  const Vector3d nan(std::numeric_limits<double>::quiet_NaN(), 0, 0);
  EXPECT_THROW(exact.first_hit(nan, Vector3d(1, 0, 0)), RangeError);
  EXPECT_THROW(exact.first_hit(Vector3d(0, 0, 1), Vector3d::Zero()), RangeError);
  EXPECT_THROW(exact.first_hit(Vector3d(0, 0, 1), Vector3d(1, 0, 0), 0.0), RangeError);
  EXPECT_FALSE(ExactShadow(mapping::CityMesh{}).first_hit(Vector3d(0, 0, 1), Vector3d(1, 0, 0)));
}

TEST(ExactShadow, RejectsBadMeshes) {
  mapping::CityMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}};
  mesh.triangles = {{0, 1, 2}};
  mesh.triangle_building = {0};
  EXPECT_THROW(ExactShadow{mesh}, RangeError);
  mesh.vertices.emplace_back(std::numeric_limits<double>::quiet_NaN(), 0, 0);
  EXPECT_THROW(ExactShadow{mesh}, RangeError);
}

}  // namespace
}  // namespace helio::shadow
