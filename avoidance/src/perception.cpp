// Perception: PCL filters and clustering, then a constant-velocity Kalman tracker.
#include "helio/avoidance/perception.hpp"

#include <pcl/filters/voxel_grid.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/extract_clusters.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace helio::avoidance {

std::vector<Cluster> extract_clusters(const pcl::PointCloud<pcl::PointXYZ>& cloud,
                                      const shadow::Environment* known_map,
                                      const PerceptionParams& p, PerceptionStats* stats) {
  PerceptionStats st;
  st.input = cloud.size();
  std::vector<Cluster> out;
  if (cloud.empty()) {
    if (stats) *stats = st;
    return out;
  }
  auto input = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>(cloud);
  auto down = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  pcl::VoxelGrid<pcl::PointXYZ> grid;
  grid.setInputCloud(input);
  const float leaf = float(p.voxel_leaf_m);
  grid.setLeafSize(leaf, leaf, leaf);
  grid.filter(*down);
  st.downsampled = down->size();

  // Points on the known map (a building, the ground) are not unknown obstacles.
  auto unknown = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  unknown->reserve(down->size());
  for (const auto& q : down->points) {
    if (known_map && known_map->clearance(Eigen::Vector3d(q.x, q.y, q.z)) < p.known_map_tolerance_m)
      continue;
    unknown->push_back(q);
  }
  // Too many unknown points (a map-less vehicle looking at walls): coarser grid, so the
  // radius searches of the clustering stay cheap. Clusters stay connected while the leaf is
  // below the cluster tolerance.
  double used_leaf = p.voxel_leaf_m;
  while (unknown->size() > std::size_t(p.max_cluster_input) &&
         2 * used_leaf <= p.cluster_tolerance_m) {
    used_leaf *= 2;
    auto coarse = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
    pcl::VoxelGrid<pcl::PointXYZ> g2;
    g2.setInputCloud(unknown);
    g2.setLeafSize(float(used_leaf), float(used_leaf), float(used_leaf));
    g2.filter(*coarse);
    unknown = coarse;
  }
  st.unknown = unknown->size();
  if (unknown->empty()) {
    if (stats) *stats = st;
    return out;
  }
  auto tree = std::make_shared<pcl::search::KdTree<pcl::PointXYZ>>();
  tree->setInputCloud(unknown);
  std::vector<pcl::PointIndices> indices;
  pcl::EuclideanClusterExtraction<pcl::PointXYZ> ec;
  ec.setClusterTolerance(p.cluster_tolerance_m);
  ec.setMinClusterSize(p.min_cluster_points);
  ec.setMaxClusterSize(std::numeric_limits<int>::max());
  ec.setSearchMethod(tree);
  ec.setInputCloud(unknown);
  ec.extract(indices);
  out.reserve(indices.size());
  for (const auto& idx : indices) {
    Cluster c;
    for (int i : idx.indices) {
      const auto& q = (*unknown)[std::size_t(i)];
      c.centroid += Eigen::Vector3d(q.x, q.y, q.z);
    }
    c.points = idx.indices.size();
    c.centroid /= double(c.points);
    double r2 = 0;
    for (int i : idx.indices) {
      const auto& q = (*unknown)[std::size_t(i)];
      r2 = std::max(r2, (Eigen::Vector3d(q.x, q.y, q.z) - c.centroid).squaredNorm());
    }
    // Half a leaf: the voxel centroids sit up to that far inside the true surface.
    c.radius_m = std::sqrt(r2) + 0.5 * used_leaf;
    out.push_back(c);
  }
  st.clusters = out.size();
  if (stats) *stats = st;
  return out;
}

void correct_for_viewpoint(std::vector<Cluster>& clusters, const Eigen::Vector3d& viewpoint) {
  for (auto& c : clusters) {
    const Eigen::Vector3d los = c.centroid - viewpoint;
    const double d = los.norm();
    if (d < 1e-6) continue;
    // Hemisphere cap of radius R: centroid at R/2 in front, rim at sqrt(R^2 + R^2/4).
    const double r = c.radius_m / std::sqrt(1.25);
    c.centroid += 0.5 * r * los / d;
    c.radius_m = r;
  }
}

ObstacleEstimate Track::estimate() const {
  ObstacleEstimate e;
  e.centre = x.head<2>();
  e.velocity = x.tail<2>();
  e.radius_m = radius_m;
  e.id = id;
  return e;
}

Tracker::Tracker(PerceptionParams p) : p_(p) { p_.validate("perception"); }

void Tracker::predict(Track& tr, double dt) const {
  if (dt <= 0) return;
  Eigen::Matrix4d F = Eigen::Matrix4d::Identity();
  F(0, 2) = F(1, 3) = dt;
  // Continuous white-acceleration noise of spectral density q, discretised exactly.
  const double q = p_.process_noise, d2 = dt * dt, d3 = d2 * dt;
  Eigen::Matrix4d Q = Eigen::Matrix4d::Zero();
  Q(0, 0) = Q(1, 1) = q * d3 / 3;
  Q(0, 2) = Q(2, 0) = Q(1, 3) = Q(3, 1) = q * d2 / 2;
  Q(2, 2) = Q(3, 3) = q * dt;
  tr.x = F * tr.x;
  tr.P = F * tr.P * F.transpose() + Q;
}

void Tracker::predict_to(double t) {
  for (auto& tr : tracks_) predict(tr, t - t_);
  t_ = std::max(t_, t);
}

void Tracker::update(const std::vector<Cluster>& clusters, double t,
                     const std::function<bool(const Eigen::Vector2d&)>& in_view) {
  predict_to(t);
  // Greedy association, nearest pair first, within the gate (widened by the track's size:
  // the visible part of a large object moves its centroid).
  struct Pair {
    double d;
    std::size_t track, cluster;
  };
  std::vector<Pair> pairs;
  for (std::size_t i = 0; i < tracks_.size(); ++i)
    for (std::size_t j = 0; j < clusters.size(); ++j) {
      const double d = (tracks_[i].x.head<2>() - clusters[j].centroid.head<2>()).norm();
      if (d <= p_.gate_m + 0.5 * tracks_[i].radius_m) pairs.push_back({d, i, j});
    }
  std::sort(pairs.begin(), pairs.end(), [](const Pair& a, const Pair& b) { return a.d < b.d; });
  std::vector<char> track_used(tracks_.size(), 0), cluster_used(clusters.size(), 0);
  const double r = p_.measurement_noise_m * p_.measurement_noise_m;
  for (const auto& pr : pairs) {
    if (track_used[pr.track] || cluster_used[pr.cluster]) continue;
    track_used[pr.track] = cluster_used[pr.cluster] = 1;
    Track& tr = tracks_[pr.track];
    const Cluster& c = clusters[pr.cluster];
    // Kalman update with z = centroid (x, y), H = [I 0].
    const Eigen::Vector2d y = c.centroid.head<2>() - tr.x.head<2>();
    const Eigen::Matrix2d S = tr.P.topLeftCorner<2, 2>() + r * Eigen::Matrix2d::Identity();
    const Eigen::Matrix<double, 4, 2> K = tr.P.leftCols<2>() * S.inverse();
    tr.x += K * y;
    tr.P = (Eigen::Matrix4d::Identity() -
            K * (Eigen::Matrix<double, 2, 4>() << 1, 0, 0, 0, 0, 1, 0, 0).finished()) *
           tr.P;
    tr.radius_m = std::max(tr.radius_m, c.radius_m);
    tr.last_seen_s = t;
    ++tr.hits;
    tr.missed = 0;
  }
  for (std::size_t i = 0; i < tracks_.size(); ++i)
    if (!track_used[i] && (!in_view || in_view(tracks_[i].x.head<2>()))) ++tracks_[i].missed;
  std::erase_if(tracks_, [&](const Track& tr) {
    return tr.missed >= p_.max_missed_frames || t - tr.last_seen_s > p_.max_unseen_s;
  });
  for (std::size_t j = 0; j < clusters.size(); ++j) {
    if (cluster_used[j]) continue;
    Track tr;
    tr.id = next_id_++;
    tr.x << clusters[j].centroid.x(), clusters[j].centroid.y(), 0, 0;
    tr.P = Eigen::Vector4d(r, r, 100, 100).asDiagonal();  // velocity unknown: +-10 m/s
    tr.radius_m = clusters[j].radius_m;
    tr.last_seen_s = t;
    tr.hits = 1;
    tracks_.push_back(tr);
  }
}

std::vector<ObstacleEstimate> Tracker::estimates(int min_hits) const {
  std::vector<ObstacleEstimate> out;
  for (const auto& tr : tracks_)
    if (tr.hits >= min_hits) out.push_back(tr.estimate());
  return out;
}

}  // namespace helio::avoidance
