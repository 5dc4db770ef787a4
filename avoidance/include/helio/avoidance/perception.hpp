// Point-cloud perception: PCL VoxelGrid downsampling, removal of the points that belong to
// the known map (their map clearance is below a tolerance), EuclideanClusterExtraction over
// a KdTree, each cluster as centroid and bounding radius, nearest-neighbour association with
// a gate, and a constant-velocity Kalman filter per track (Eigen) that estimates the
// obstacle's velocity, which the report assumes known (its Assumption 3).
#pragma once

#include "helio/avoidance/control.hpp"
#include "helio/avoidance/params.hpp"
#include "helio/shadow/environment.hpp"

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <Eigen/Core>

#include <functional>
#include <vector>

namespace helio::avoidance {

/// One Euclidean cluster.
struct Cluster {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();  ///< Mean of its points, m.
  double radius_m = 0;  ///< Largest distance of a point from the centroid plus half a leaf, m.
  std::size_t points = 0;
};

/// Counts of one frame's stages (for logs and benchmarks).
struct PerceptionStats {
  std::size_t input = 0, downsampled = 0, unknown = 0, clusters = 0;
};

/// VoxelGrid + known-map removal + Euclidean clustering of one cloud. `known_map` may be
/// null (nothing is removed: the reactive mode has no map).
std::vector<Cluster> extract_clusters(const pcl::PointCloud<pcl::PointXYZ>& cloud,
                                      const shadow::Environment* known_map,
                                      const PerceptionParams& p, PerceptionStats* stats = nullptr);

/// A range sensor sees only the near side of an obstacle: the centroid of a sphere's visible
/// cap lies about R/2 in front of its centre and the cap's bounding radius is about
/// sqrt(5)/2 R. Moves each centroid R/2 away from `viewpoint` along the line of sight and
/// sets the radius to the estimated R (kept at least the visible radius minus R/2), so that
/// the estimate stays put while the viewing direction turns (velocity bias otherwise).
void correct_for_viewpoint(std::vector<Cluster>& clusters, const Eigen::Vector3d& viewpoint);

/// A tracked obstacle: constant-velocity Kalman filter over (x, y, vx, vy).
struct Track {
  int id = 0;
  Eigen::Vector4d x = Eigen::Vector4d::Zero();      ///< State x, y, vx, vy (m, m/s).
  Eigen::Matrix4d P = Eigen::Matrix4d::Identity();  ///< Covariance.
  double radius_m = 0;                              ///< Largest cluster radius seen, m.
  double last_seen_s = 0;                           ///< Time of the last associated cluster, s.
  int hits = 0, missed = 0;
  ObstacleEstimate estimate() const;
};

/// Associates clusters to tracks and filters them.
class Tracker {
 public:
  explicit Tracker(PerceptionParams p);
  /// Predicts every track to t, associates the clusters (greedy nearest first within the
  /// gate), updates, opens tracks for the rest and drops tracks missed too often.
  /// `in_view` (optional) says whether a predicted position is inside the sensor's view: a
  /// track outside it is not counted as missed, only aged (PerceptionParams::max_unseen_s).
  void update(const std::vector<Cluster>& clusters, double t,
              const std::function<bool(const Eigen::Vector2d&)>& in_view = {});
  /// Predicts the tracks to t without measurements (a frame with nothing in view, or no frame).
  void predict_to(double t);
  const std::vector<Track>& tracks() const { return tracks_; }
  /// Tracks seen at least `min_hits` times, as planar estimates.
  std::vector<ObstacleEstimate> estimates(int min_hits = 2) const;

 private:
  void predict(Track& tr, double dt) const;
  PerceptionParams p_;
  std::vector<Track> tracks_;
  double t_ = 0;
  int next_id_ = 1;
};

}  // namespace helio::avoidance
