// Perception: clustering counts and centroids against known obstacles, known-map removal,
// and the Kalman tracker's velocity error for a known constant-velocity obstacle.
#include "helio/avoidance/perception.hpp"
#include "helio/avoidance/sensor.hpp"
#include "helio/planning/prism_scene.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

namespace helio::avoidance {
namespace {

/// n points evenly on a sphere (Fibonacci lattice); their mean is the centre to O(1/n).
void add_sphere(pcl::PointCloud<pcl::PointXYZ>& c, const Eigen::Vector3d& centre, double r, int n) {
  const double golden = std::numbers::pi * (3 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1 - (i + 0.5) * 2.0 / n, rho = std::sqrt(1 - z * z), a = golden * i;
    const Eigen::Vector3d p = centre + r * Eigen::Vector3d(rho * std::cos(a), rho * std::sin(a), z);
    c.push_back(pcl::PointXYZ(float(p.x()), float(p.y()), float(p.z())));
  }
}

TEST(Perception, ClustersMatchTheObstacles) {
  // Three spheres (radii 2, 3, 4) far apart: three clusters, centroids at the centres,
  // radii between R - leaf and R + leaf (voxel centroids lie inside the surface).
  pcl::PointCloud<pcl::PointXYZ> cloud;
  const Eigen::Vector3d c[3] = {{10, 0, 50}, {30, 20, 50}, {0, 40, 55}};
  const double r[3] = {2, 3, 4};
  for (int i = 0; i < 3; ++i) add_sphere(cloud, c[i], r[i], 4000);
  PerceptionParams p;
  PerceptionStats st;
  auto clusters = extract_clusters(cloud, nullptr, p, &st);
  ASSERT_EQ(clusters.size(), 3u);
  EXPECT_EQ(st.input, 12000u);
  EXPECT_LT(st.downsampled, st.input);
  for (int i = 0; i < 3; ++i) {
    const auto it = std::min_element(clusters.begin(), clusters.end(), [&](auto& a, auto& b) {
      return (a.centroid - c[i]).norm() < (b.centroid - c[i]).norm();
    });
    EXPECT_LT((it->centroid - c[i]).norm(), 0.1) << i;
    EXPECT_GT(it->radius_m, r[i] - p.voxel_leaf_m);
    EXPECT_LT(it->radius_m, r[i] + p.voxel_leaf_m);
  }
}

TEST(Perception, PointsOnTheKnownMapAreRemoved) {
  // A prism building [0,20]^2 x [0,80] is on the map; points sampled on its wall and roof are
  // removed, the sphere beside it stays: one cluster.
  planning::PrismSceneConfig cfg;
  cfg.bounds = Eigen::AlignedBox3d(Eigen::Vector3d(-100, -100, 0), Eigen::Vector3d(100, 100, 150));
  cfg.prisms.push_back(Eigen::AlignedBox3d(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(20, 20, 80)));
  const planning::PrismScene map(cfg);
  pcl::PointCloud<pcl::PointXYZ> cloud;
  for (int i = 0; i <= 40; ++i)
    for (int j = 0; j <= 40; ++j) {
      cloud.push_back(pcl::PointXYZ(0.f, float(i) * 0.5f, 40.f + float(j) * 0.5f));  // wall x = 0
      cloud.push_back(pcl::PointXYZ(float(i) * 0.5f, float(j) * 0.5f, 80.f));        // roof
    }
  add_sphere(cloud, {-20, 10, 60}, 3, 2000);
  PerceptionParams p;
  EXPECT_GE(extract_clusters(cloud, nullptr, p).size(), 2u);  // without the map: wall too
  const auto clusters = extract_clusters(cloud, &map, p);
  ASSERT_EQ(clusters.size(), 1u);
  EXPECT_LT((clusters[0].centroid - Eigen::Vector3d(-20, 10, 60)).norm(), 0.1);
}

TEST(Perception, KalmanVelocityFromSensorFrames) {
  // A sphere (radius 3) crossing in front of a fixed sensor at (3, -2) m/s, seen through the
  // simulated sensor with 3 cm range noise at 10 Hz for 4 s: the track's velocity error must
  // end below 0.3 m/s (the centroid of the visible cap moves with the sphere, so the only
  // errors are noise and the cap's shape change).
  SensorParams sp;
  sp.h_rays = 160;
  sp.v_rays = 24;
  RangeSensor sensor(sp, nullptr, 3);
  DynamicObstacle o;
  o.radius_m = 3;
  o.start = {35, 10, 0};
  o.motion = ObstacleMotion::ConstantVelocity;
  o.velocity = {3, -2, 0};
  PerceptionParams pp;
  Tracker tracker(pp);
  double err = 1e9;
  for (int k = 0; k <= 40; ++k) {
    const double t = 0.1 * k;
    const auto f = sensor.scan(Eigen::Vector3d::Zero(), 0, {o}, t);
    tracker.update(extract_clusters(f.cloud, nullptr, pp), t);
    ASSERT_EQ(tracker.tracks().size(), 1u) << "frame " << k;
    err = (tracker.tracks()[0].x.tail<2>() - o.velocity.head<2>()).norm();
  }
  EXPECT_EQ(tracker.tracks()[0].hits, 41);
  EXPECT_LT(err, 0.3);
}

TEST(Perception, TracksAreKeptApartAndDropped) {
  // Two obstacles 20 m apart moving in opposite directions keep their own tracks; when both
  // vanish the tracks are dropped after max_missed_frames frames.
  PerceptionParams pp;
  Tracker tr(pp);
  for (int k = 0; k < 20; ++k) {
    const double t = 0.1 * k;
    std::vector<Cluster> cs(2);
    cs[0].centroid = {0 + 2 * t, 0, 0};
    cs[1].centroid = {0 - 2 * t, 20, 0};
    cs[0].radius_m = cs[1].radius_m = 1;
    tr.update(cs, t);
  }
  ASSERT_EQ(tr.tracks().size(), 2u);
  for (const auto& t : tr.tracks()) EXPECT_NEAR(t.x[2], t.x[1] < 10 ? 2.0 : -2.0, 0.05);
  for (int k = 20; k < 20 + pp.max_missed_frames; ++k) tr.update({}, 0.1 * k);
  EXPECT_TRUE(tr.tracks().empty());
}

}  // namespace
}  // namespace helio::avoidance
