// First hit of a ray against the city mesh, for the protocol's `raycast` method. CGAL stays in
// raycast.cpp (an AABB tree of Epick triangles, built on the first query).
#pragma once

#include "helio/mapping/city_model.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>

namespace helio::server {

/// Where a ray first meets the mesh.
struct RayHit {
  double distance_m = 0;                               ///< Along the unit direction, metres.
  Eigen::Vector3d point = Eigen::Vector3d::Zero();     ///< Local ENU metres.
  std::uint32_t building = 0;                          ///< CityMesh::triangle_building of the hit.
};

/// Ray queries over a CityMesh. The AABB tree is built on the first query (thread-safe,
/// std::call_once); queries are const and may run on many threads at once.
class Raycaster {
 public:
  /// Keeps `mesh` alive; degenerate triangles are skipped.
  explicit Raycaster(std::shared_ptr<const mapping::CityMesh> mesh);
  ~Raycaster();
  Raycaster(const Raycaster&) = delete;
  Raycaster& operator=(const Raycaster&) = delete;

  /// Nearest intersection of the ray origin + u * d / |d|, 0 <= u <= max_distance_m, with a
  /// triangle (a ray starting on a surface hits it at distance 0). Throws RangeError for a
  /// non-finite origin, a zero or non-finite direction, or max_distance_m not > 0.
  std::optional<RayHit> first_hit(
      const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
      double max_distance_m = std::numeric_limits<double>::infinity()) const;

  /// Triangles in the tree (builds it).
  std::size_t triangle_count() const;

 private:
  struct Impl;
  void build() const;
  std::shared_ptr<const mapping::CityMesh> mesh_;
  mutable std::once_flag once_;
  mutable std::unique_ptr<Impl> impl_;
};

}  // namespace helio::server
