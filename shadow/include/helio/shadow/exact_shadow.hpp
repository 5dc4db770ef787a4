// Exact sun-shadow point test: does the ray from a point towards the sun hit the city mesh?
//
// This is the line-of-sight test of the report (section "Shadow Area", after Huang and Savkin),
// with the sun at infinity: parallel rays, so a ray from p along the unit sun direction s
// replaces the segment to a finite sun position. Predicates are CGAL's exact ones (Epick) on
// the double inputs, over an AABB tree of all triangles of the mesh.
#pragma once

#include "helio/mapping/city_model.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <vector>

namespace helio::shadow {

/// Distance along the sun direction at which the shadow ray starts, metres. A point lying
/// exactly on a surface (a roof, a wall) is tested from p + kShadowRayOffsetM * s, so a
/// roof point is sunlit when nothing is above it and a wall point is sunlit when the wall
/// faces the sun. The atlas uses the same offset so both agree at cell centres.
inline constexpr double kShadowRayOffsetM = 1e-6;

/// Where a ray first meets the city mesh.
struct RayHit {
  double distance_m = 0;                            ///< Along the unit direction, metres.
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  ///< Local ENU metres.
  std::uint32_t building = 0;                       ///< CityMesh::triangle_building of the hit.
};

/// Exact shadow queries against a city mesh. Construction builds the AABB tree (O(n log n));
/// all queries are const and safe to call from many threads at once.
class ExactShadow {
 public:
  /// Copies the mesh's triangles (local ENU metres). Degenerate triangles are skipped.
  /// Throws RangeError for a triangle index out of range or a non-finite vertex.
  explicit ExactShadow(const mapping::CityMesh& mesh);
  ~ExactShadow();
  ExactShadow(ExactShadow&&) noexcept;
  ExactShadow& operator=(ExactShadow&&) noexcept;
  ExactShadow(const ExactShadow&) = delete;
  ExactShadow& operator=(const ExactShadow&) = delete;

  /// True when direct sun does not reach p: the sun is at or below the horizon
  /// (sun_enu.z() <= 0), or the ray p + t*s, t >= kShadowRayOffsetM, hits a triangle.
  /// sun_enu: unit vector towards the sun, local ENU (need not be normalised exactly).
  bool shaded(const Eigen::Vector3d& p, const Eigen::Vector3d& sun_enu) const;
  /// !shaded(p, sun_enu).
  bool sunlit(const Eigen::Vector3d& p, const Eigen::Vector3d& sun_enu) const {
    return !shaded(p, sun_enu);
  }
  /// Index (CityMesh::triangle_building) of the building whose triangle the shadow ray hits
  /// first (nearest to p); std::nullopt when p is sunlit or the sun is below the horizon
  /// (then the earth, not a building, blocks it).
  std::optional<std::uint32_t> first_blocker(const Eigen::Vector3d& p,
                                             const Eigen::Vector3d& sun_enu) const;
  /// Nearest intersection of the ray origin + u * d / |d|, 0 <= u <= max_distance_m, with a
  /// triangle (a ray starting on a surface hits it at distance 0): the server's `raycast` and
  /// the simulated range sensor. Throws RangeError for a non-finite origin, a zero or
  /// non-finite direction, or max_distance_m not > 0.
  std::optional<RayHit> first_hit(
      const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
      double max_distance_m = std::numeric_limits<double>::infinity()) const;
  /// shaded() for many points, in parallel (TBB); out[i] = 1 when points[i] is shaded.
  std::vector<std::uint8_t> shaded_batch(const std::vector<Eigen::Vector3d>& points,
                                         const Eigen::Vector3d& sun_enu) const;

  /// Bounding box of the triangles, local ENU metres (empty box for an empty mesh).
  Eigen::AlignedBox3d bounds() const;
  /// Number of triangles in the tree (after dropping degenerate ones).
  std::size_t triangle_count() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace helio::shadow
