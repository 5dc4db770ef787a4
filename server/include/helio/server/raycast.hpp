// First hit of a ray against the city mesh, for the protocol's `raycast` method: the shadow
// layer's ExactShadow::first_hit, with the AABB tree built on the first query rather than at
// start-up.
#pragma once

#include "helio/mapping/city_model.hpp"
#include "helio/shadow/exact_shadow.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>

namespace helio::server {

/// Where a ray first meets the mesh.
using RayHit = shadow::RayHit;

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
  const shadow::ExactShadow& tree() const;
  std::shared_ptr<const mapping::CityMesh> mesh_;
  mutable std::once_flag once_;
  mutable std::unique_ptr<shadow::ExactShadow> tree_;
};

}  // namespace helio::server
