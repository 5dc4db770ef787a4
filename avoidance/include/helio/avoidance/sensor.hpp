// A simulated forward range sensor: rays on a regular grid over the fields of view, cast
// against the known city (a WorldCaster) and the unknown obstacles, with Gaussian range noise
// and random dropouts (seeded). Frames are pcl::PointCloud<pcl::PointXYZ> in local ENU metres.
#pragma once

#include "helio/avoidance/kinematics.hpp"
#include "helio/avoidance/obstacles.hpp"
#include "helio/avoidance/params.hpp"
#include "helio/mapping/city_model.hpp"
#include "helio/shadow/exact_shadow.hpp"

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <memory>
#include <optional>
#include <random>
#include <vector>

namespace helio::avoidance {

/// Ray casting against the static, known world. Thread-safe const queries.
class WorldCaster {
 public:
  virtual ~WorldCaster() = default;
  /// First s in [0, max_s] where origin + s * dir (dir unit) hits the world; nullopt: none.
  virtual std::optional<double> cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                                     double max_s) const = 0;
};

/// Axis-aligned boxes (prism buildings) and a ground plane z = ground_z, by slab tests.
class BoxCaster final : public WorldCaster {
 public:
  BoxCaster(std::vector<Eigen::AlignedBox3d> boxes, double ground_z);
  std::optional<double> cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                             double max_s) const override;

 private:
  std::vector<Eigen::AlignedBox3d> boxes_;
  double ground_z_;
};

/// A city mesh (shadow::ExactShadow's AABB tree: bounded rays are tested as segments of the
/// sensor's reach first, so the tree prunes to it) and a ground plane z = ground_z.
class MeshCaster final : public WorldCaster {
 public:
  /// Copies the triangles (degenerate ones skipped).
  MeshCaster(const mapping::CityMesh& mesh, double ground_z);
  std::optional<double> cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                             double max_s) const override;

 private:
  shadow::ExactShadow mesh_;
  double ground_z_;
};

/// What one frame saw.
struct SensorFrame {
  pcl::PointCloud<pcl::PointXYZ> cloud;  ///< Hit points, local ENU m.
  std::size_t rays = 0;                  ///< Rays cast.
  std::size_t obstacle_hits = 0;         ///< Returns from unknown obstacles (ground truth).
};

/// The sensor. Rays are spread evenly over [-h_fov/2, h_fov/2] about the heading and
/// [-v_fov/2, v_fov/2] about the horizontal (centres of equal cells); with one ray the
/// centre direction. Not thread-safe (owns its random generator).
class RangeSensor {
 public:
  /// Throws RangeError for invalid params. `world` may be null (only obstacles are seen).
  RangeSensor(SensorParams params, std::shared_ptr<const WorldCaster> world, std::uint64_t seed);

  const SensorParams& params() const { return p_; }
  /// Unit ray directions for a vehicle heading (rad from east), local ENU.
  std::vector<Eigen::Vector3d> directions(double heading) const;
  /// One frame from position `origin` with the vehicle heading, obstacles at time t.
  SensorFrame scan(const Eigen::Vector3d& origin, double heading,
                   const std::vector<DynamicObstacle>& obstacles, double t);

 private:
  SensorParams p_;
  std::shared_ptr<const WorldCaster> world_;
  std::mt19937_64 rng_;
};

}  // namespace helio::avoidance
