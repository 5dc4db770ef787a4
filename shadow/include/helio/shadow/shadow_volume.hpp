// Exact sun-shadow volumes per building and time slot (like ArcGIS "Sun Shadow Volume").
//
// The shadow volume of a building B at a sun direction s (unit, towards the sun) is the set of
// points p outside B whose ray p + t s (0 < t <= L) meets B, cut below by the ground plane:
//
//   V = ((B (+) [0, L](-s)) ∩ {z >= ground}) \ B
//
// where (+) is the Minkowski sum with a segment. It is built exactly (CGAL Epeck) as the
// union of the prisms swept by B's back-facing triangles, clipped at the ground, minus B.
// A building whose surface intersects itself has no well-defined inside to subtract; its
// volume is the set the exact point test shades, every point whose sun segment meets one of
// its triangles, the building included (ShadowVolume::includes_building).
// See docs/shadow_volumes.md for the method, the measured cost and the limits.
//
// CGAL stays out of this header: the result is an indexed triangle mesh in doubles, and
// to_surface_mesh() turns it into any CGAL::Surface_mesh-like type in the caller.
#pragma once

#include "helio/mapping/city_model.hpp"
#include "helio/shadow/environment.hpp"
#include "helio/shadow/time.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

namespace helio::shadow {

/// Parameters of the shadow-volume construction. Defaults in docs/shadow_volumes.md.
struct ShadowVolumeOptions {
  /// Ground plane height, local metres. NaN: the lowest vertex of the whole CityMesh
  /// (the bundle's lowest base).
  double ground_z_m = std::numeric_limits<double>::quiet_NaN();
  /// Maximum shadow length along the ray, metres (> 0). Infinity: untruncated, every shadow
  /// runs down to the ground (finite for a sun above the horizon).
  double max_length_m = std::numeric_limits<double>::infinity();
  /// Polled between the exact Boolean steps and inside each corefinement; when it returns true the
  /// building is abandoned and reported kCancelled (a server's per-request time limit). Empty:
  /// never.
  std::function<bool()> should_stop;
  /// CPU-time limit per building, seconds (> 0; the building's thread's CPU time, so the same
  /// buildings finish on a loaded machine as on an idle one). A building not finished by then is
  /// kFailed with a problem naming the limit, and the next one starts: it bounds what one awkward
  /// building (a self-intersecting surface with many nearly coplanar faces) costs a whole-city
  /// run. Checked where should_stop is polled. Infinity: no limit.
  double building_time_limit_s = std::numeric_limits<double>::infinity();
};

/// Outcome of one building's construction.
enum class ShadowVolumeStatus {
  kOk,               ///< `vertices`/`triangles` hold a closed, valid volume.
  kEmpty,            ///< Nothing to shade above the ground (e.g. building entirely below it).
  kSunBelowHorizon,  ///< Sun at or below the horizon: everything is shaded, no volume built.
  kFailed,           ///< The building's mesh could not be made a solid, or a Boolean failed.
  kCancelled,        ///< options.should_stop returned true before the volume was finished.
};

/// Printable name of a status ("ok", "empty", "sun below horizon", "failed", "cancelled").
const char* to_string(ShadowVolumeStatus status);

/// One building's shadow volume at one sun position.
struct ShadowVolume {
  std::uint32_t building = 0;    ///< Index into the CityMesh's building numbering.
  std::string building_id;       ///< Source id when known (empty otherwise).
  UtcTime time;                  ///< Time slot the sun position belongs to (informational).
  double sun_azimuth_rad = 0;    ///< From true north, eastward.
  double sun_elevation_rad = 0;  ///< Of direction_enu, = asin(s.z).
  Eigen::Vector3d sun_direction_enu{0, 0, 1};  ///< Unit vector towards the sun used.
  double ground_z_m = 0;                       ///< Ground plane actually used, local metres.
  double sweep_length_m = 0;                   ///< Sweep length L actually used, metres.
  ShadowVolumeStatus status = ShadowVolumeStatus::kEmpty;
  std::string problem;  ///< Why kFailed (names the building); "cancelled" for kCancelled.
  /// The building mesh was repaired first: open holes filled, or overlapping closed parts unioned.
  bool building_repaired = false;
  /// The building's surface intersects itself (overlapping walls of one surface, a part that
  /// intersects itself, parts whose union is not manifold), so it bounds no solid to subtract:
  /// the volume is then every point above the ground whose segment p + t s, 0 <= t <= L, meets
  /// one of the building's triangles, the inside of the building included.
  bool includes_building = false;

  /// Closed triangle mesh, local ENU metres, outward-oriented (counter-clockwise from outside).
  std::vector<Eigen::Vector3d> vertices;
  std::vector<mapping::TriangleIndices> triangles;
  /// Volume of the exact (rational) result after its rounding repair, m^3, rounded once.
  double volume_m3 = 0;

  /// Local edits (edge collapses and flips) that the rounding to doubles needed to keep the
  /// mesh valid (docs/shadow_volumes.md, step 6), and the largest distance they moved the
  /// surface, metres (at most 1e-6 m).
  int rounding_edits = 0;
  double rounding_moved_m = 0;

  /// Checks on the rounded double mesh (CGAL Polygon_mesh_processing, Epick).
  bool closed = false;  ///< is_closed (and 2-manifold, since it is a Surface_mesh).
  /// does_self_intersect, or a triangle whose three rounded points lie on one line.
  bool self_intersecting = false;
  bool bounds_volume = false;  ///< does_bound_a_volume.
  /// The exact volume touches itself along an edge or at a vertex (e.g. a wing's shadow wrapping
  /// round a lower part of the same building). Its mesh then repeats those vertices, so it is
  /// closed and manifold as a mesh but CGAL reports it self_intersecting where it touches.
  bool touches_itself = false;
  /// True when status is kOk and the double mesh passed all three checks.
  bool valid() const {
    return status == ShadowVolumeStatus::kOk && closed && !self_intersecting && bounds_volume;
  }
  /// valid(), or a closed mesh of a volume that touches itself (usable for point location and
  /// export; only the touching is reported as self-intersection).
  bool usable() const {
    return valid() || (status == ShadowVolumeStatus::kOk && closed && touches_itself);
  }
};

/// Progress report: buildings done so far, buildings in total.
using ShadowVolumeProgress = std::function<void(std::size_t done, std::size_t total)>;

/// Shadow volume of one building (index into mesh.triangle_building numbering) for the sun
/// direction `sun` (towards the sun, local ENU, need not be normalised). Throws RangeError
/// for a non-finite or zero direction, a building index without triangles, or a
/// max_length_m that is not > 0. A sun at or below the horizon gives kSunBelowHorizon.
ShadowVolume compute_shadow_volume(const mapping::CityMesh& mesh, std::uint32_t building,
                                   const Eigen::Vector3d& sun,
                                   const ShadowVolumeOptions& options = {});

/// Shadow volumes of the listed buildings (all buildings present in the mesh when `buildings`
/// is empty) for one sun position and time slot; `ids[i]` names building i when given.
/// One result per building, in order; a building that fails is reported, not thrown.
std::vector<ShadowVolume> compute_shadow_volumes(const mapping::CityMesh& mesh,
                                                 const SunPosition& sun, UtcTime time,
                                                 const ShadowVolumeOptions& options = {},
                                                 const std::vector<std::uint32_t>& buildings = {},
                                                 const std::vector<std::string>& ids = {},
                                                 const ShadowVolumeProgress& progress = {});

/// Where a point lies relative to a shadow volume.
enum class VolumeSide { kInside, kOutside, kOnBoundary };

/// Point-in-volume test over one ShadowVolume (CGAL::Side_of_triangle_mesh on an AABB tree of
/// the double mesh). Build once, query many times; queries are thread-safe.
class ShadowVolumeLocator {
 public:
  /// Throws RangeError when the volume is not usable().
  explicit ShadowVolumeLocator(const ShadowVolume& volume);
  ~ShadowVolumeLocator();
  ShadowVolumeLocator(ShadowVolumeLocator&&) noexcept;
  ShadowVolumeLocator& operator=(ShadowVolumeLocator&&) noexcept;

  /// Side of p (local ENU metres). Exact predicates on the double mesh.
  VolumeSide side(const Eigen::Vector3d& p) const;
  /// Distance from p to the volume's surface, metres.
  double distance_to_surface(const Eigen::Vector3d& p) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Copies a ShadowVolume's mesh into a CGAL::Surface_mesh-like type (e.g.
/// CGAL::Surface_mesh<CGAL::Epick::Point_3>) without pulling CGAL into this header.
template <class SurfaceMesh>
SurfaceMesh to_surface_mesh(const ShadowVolume& volume) {
  using Point = typename SurfaceMesh::Point;
  using Vertex = typename SurfaceMesh::Vertex_index;
  SurfaceMesh out;
  std::vector<Vertex> handles;
  handles.reserve(volume.vertices.size());
  for (const auto& v : volume.vertices)
    handles.push_back(out.add_vertex(Point(v.x(), v.y(), v.z())));
  for (const auto& t : volume.triangles) out.add_face(handles[t[0]], handles[t[1]], handles[t[2]]);
  return out;
}

}  // namespace helio::shadow
