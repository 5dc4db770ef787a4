// Shadow atlas: which cells of the air volume above a city are shaded, per time slot.
//
// Representation: per slot, per column (x, y cell), the sorted, disjoint list of shaded z-cell
// ranges [k0, k1). Cell k of a column has its centre at z0 + (k + 0.5) * resolution; a cell is
// shaded iff ExactShadow::shaded() says so at its centre (same ray offset, same closed-triangle
// convention), so the atlas is exact at cell centres. A point query answers for the cell that
// contains the point. Construction shears space so that sun rays are vertical and rasterises
// each triangle's shadow prism column by column (docs/atlas.md).
//
// File format version 2 (little-endian, docs/atlas.md): a 256-byte header (magic "HELIOATL",
// version, bundle id, origin, grid, slot count, CRC-32 of the directory), a slot table (UTC
// time, sun vector, where the slot's blocks are), per slot an index of blocks of 16 x 16
// columns (offset and CRC-32 of each), the blocks (empty when all sunlit, one byte when all
// shaded, a map and 1 byte or 4 bits per shaded column when all are shaded from the ground
// up, else two-bit column codes and compact ranges), and a SHA-256 of all that. Read by
// mmap; every block's checksum and structure is verified on open.
#pragma once

#include "helio/mapping/city_model.hpp"
#include "helio/shadow/exact_shadow.hpp"
#include "helio/shadow/time.hpp"

#include <nlohmann/json_fwd.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace helio::shadow {

inline constexpr std::uint32_t kAtlasFormatVersion = 2;
/// The earlier per-column format: refused by Atlas::open with a message to rebuild.
inline constexpr std::uint32_t kAtlasFormatVersionPerColumn = 1;

/// Shaded cells [k0, k1) of one column, k1 > k0, cell indices counted up from the ground.
struct CellRange {
  std::uint16_t k0 = 0;
  std::uint16_t k1 = 0;
  friend bool operator==(const CellRange&, const CellRange&) = default;
};

/// The atlas grid: nx * ny columns of nz cubic cells. Column (ix, iy) covers
/// [x_min + ix*res, x_min + (ix+1)*res) x [y_min + iy*res, ...); columns are numbered
/// iy * nx + ix. Limits: nz <= 65535, nx * ny < 2^32.
struct AtlasGrid {
  double x_min_m = 0;       ///< West edge of the extent, local metres.
  double y_min_m = 0;       ///< South edge of the extent, local metres.
  double z0_m = 0;          ///< Ground: bottom of cell 0, local metres.
  double resolution_m = 1;  ///< Cell edge, metres.
  std::uint32_t nx = 0;     ///< Columns east-west.
  std::uint32_t ny = 0;     ///< Columns south-north.
  std::uint32_t nz = 0;     ///< Cells per column.

  std::size_t columns() const { return std::size_t{nx} * ny; }
  double x_max_m() const { return x_min_m + nx * resolution_m; }
  double y_max_m() const { return y_min_m + ny * resolution_m; }
  double z_top_m() const { return z0_m + nz * resolution_m; }
  /// Centre of cell (ix, iy, k), local metres.
  Eigen::Vector3d cell_centre(std::uint32_t ix, std::uint32_t iy, std::uint32_t k) const {
    return {x_min_m + (ix + 0.5) * resolution_m, y_min_m + (iy + 0.5) * resolution_m,
            z0_m + (k + 0.5) * resolution_m};
  }
};

/// How the grid is chosen from a city's bounding box. Defaults in docs/atlas.md.
struct AtlasGridOptions {
  std::optional<Eigen::AlignedBox2d> extent;  ///< x/y box, local metres; default: bbox's.
  double resolution_m = 1.0;                  ///< Cell edge, metres, > 0.
  std::optional<double> top_m;  ///< Height of the volume above z0, metres; default below.
  double top_margin_m = 10.0;   ///< Default top = highest building above z0 + this, metres.
  std::optional<double> z0_m;   ///< Ground, local metres; default: bbox's lowest z.
};

/// Grid covering `options.extent` (or the bbox's x/y) rounded outwards to whole cells from
/// its south-west corner. Throws RangeError for a non-positive resolution, an empty extent,
/// or a grid beyond the limits of AtlasGrid.
AtlasGrid make_grid(const Eigen::AlignedBox3d& city_bbox, const AtlasGridOptions& options = {});

/// Shaded cells of one slot: CSR over columns.
struct SlotShadow {
  std::vector<std::uint32_t> offsets;  ///< columns + 1 entries into ranges.
  std::vector<CellRange> ranges;       ///< Per column sorted, disjoint, not touching.

  /// The ranges of column c (= iy * nx + ix).
  std::span<const CellRange> column(std::size_t c) const {
    return {ranges.data() + offsets[c], ranges.data() + offsets[c + 1]};
  }
  /// Is cell k of column c shaded?
  bool shaded(std::size_t c, std::uint32_t k) const;
  /// Number of shaded cells over all columns.
  std::uint64_t shaded_cells() const;
};

/// The fast construction: for each triangle, the columns whose sheared line crosses it get
/// the z-interval where the triangle is above them along the sun ray (O(1) per column);
/// the union per column is rounded to cell centres. Triangles of closed, consistently
/// oriented buildings are used only when they face the sun (the last crossing of a ray
/// leaving a closed solid is through a sun-facing face); open buildings use all triangles.
/// Meshes may extend beyond the grid: their shadows into the grid count. Thread-safe const.
class ShadowRasterizer {
 public:
  /// Copies the mesh. Throws RangeError for indices out of range or non-finite vertices.
  ShadowRasterizer(const mapping::CityMesh& mesh, const AtlasGrid& grid);
  ~ShadowRasterizer();
  ShadowRasterizer(ShadowRasterizer&&) noexcept;
  ShadowRasterizer& operator=(ShadowRasterizer&&) noexcept;

  /// Shaded cells for the sun direction sun_enu (unit vector towards the sun, local ENU).
  /// Sun at or below the horizon: every cell is shaded. Parallel over column strips (TBB).
  SlotShadow compute(const Eigen::Vector3d& sun_enu) const;

  const AtlasGrid& grid() const;
  /// Buildings found closed and consistently oriented (only their sun-facing faces are used).
  std::size_t closed_buildings() const;
  std::size_t buildings() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// One time slot: a UTC instant and the sun direction then (unit vector, local ENU).
struct AtlasSlot {
  UtcTime time;
  Eigen::Vector3d sun_enu{0, 0, 1};
};

/// Slots start, start+step, ... <= end whose sun (sun_position at origin) is above the horizon.
/// Throws RangeError for step <= 0, end < start, or more than 100000 slots.
std::vector<AtlasSlot> daylight_slots(const mapping::GeoPoint& origin, UtcTime start, UtcTime end,
                                      double step_s);

/// An atlas in memory, as written to disk.
struct AtlasData {
  std::string bundle_id;     ///< Of the bundle it was built from (at most 64 characters).
  mapping::GeoPoint origin;  ///< Bundle origin: sun_position for the exact mode.
  AtlasGrid grid;
  double mesh_top_z_m = 0;          ///< Highest mesh vertex: above it every point is sunlit.
  double step_s = 0;                ///< Nominal slot spacing, seconds (0: not uniform / one slot).
  std::vector<AtlasSlot> slots;     ///< Strictly increasing times.
  std::vector<SlotShadow> shadows;  ///< One per slot.
};

/// Called after each slot: (slots done, slots total).
using AtlasProgress = std::function<void(std::size_t, std::size_t)>;

/// Builds an atlas of `mesh` for `slots`. city_bbox gives the default extent, z0 and top.
AtlasData build_atlas(const mapping::CityMesh& mesh, const std::string& bundle_id,
                      const mapping::GeoPoint& origin, const Eigen::AlignedBox3d& city_bbox,
                      const std::vector<AtlasSlot>& slots, const AtlasGridOptions& options = {},
                      double step_s = 0, const AtlasProgress& progress = {});

/// Writes `data` to `file` atomically (temporary sibling, then rename). Throws InputError
/// naming the file when it cannot be written, RangeError for inconsistent data.
void write_atlas(const AtlasData& data, const std::filesystem::path& file);

/// Answer of an atlas query.
enum class Light : std::uint8_t {
  kSunlit,
  kShaded,
  kUnknown,  ///< Outside the extent, above a top lower than the mesh, or no slot near t.
};

/// A memory-mapped atlas file. Queries are const, lock-free and thread-safe.
///
/// Point rules (docs/atlas.md): inside the grid, the answer of the cell containing p; below z0,
/// kShaded (under the ground); at or above the top, kSunlit when the top is at or above the
/// highest mesh vertex, else kUnknown; outside the extent horizontally, kUnknown.
/// Time rule: the nearest slot when it is at most step_s/2 away (ties: the earlier slot);
/// otherwise kShaded if the sun is below the horizon at t, else kUnknown.
class Atlas {
 public:
  /// Maps and validates `file`: header, sizes, the directory CRC-32, every block's CRC-32 and
  /// structure (a corrupt block is named by slot and block), and the SHA-256 of the file.
  /// A non-empty expected_bundle_id must match. Throws InputError naming file and problem.
  static Atlas open(const std::filesystem::path& file, const std::string& expected_bundle_id = {});
  ~Atlas();
  Atlas(Atlas&&) noexcept;
  Atlas& operator=(Atlas&&) noexcept;

  const std::string& bundle_id() const;
  const mapping::GeoPoint& origin() const;
  const AtlasGrid& grid() const;
  double mesh_top_z_m() const;
  double step_s() const;
  /// Size of the file, bytes, and the SHA-256 (hex) of all its bytes but the trailing digest,
  /// as verified on open.
  std::size_t file_bytes() const;
  const std::string& sha256() const;
  std::size_t slot_count() const;
  /// Slot i's time and sun vector; i < slot_count() (unchecked).
  AtlasSlot slot(std::size_t i) const;

  /// Ranges of column (ix, iy) in slot i, unchecked: decoded into `buffer` (cleared first),
  /// which the returned span views.
  std::span<const CellRange> column(std::size_t slot, std::uint32_t ix, std::uint32_t iy,
                                    std::vector<CellRange>& buffer) const;
  /// Light at p in slot i (i < slot_count(), unchecked), by the point rules above.
  Light lookup(const Eigen::Vector3d& p, std::size_t slot) const;
  /// The slot that answers for time t by the time rule, if any.
  std::optional<std::size_t> slot_for(UtcTime t) const;
  /// Light at p at time t by the time and point rules (calls sun_position only when no slot
  /// is near t).
  Light lookup(const Eigen::Vector3d& p, UtcTime t) const;
  /// Exact mode: ExactShadow at the true sun position for t at the atlas origin.
  bool sunlit_exact(const Eigen::Vector3d& p, UtcTime t, const ExactShadow& exact) const;
  /// lookup(p, t), falling back to the exact mode where the atlas answers kUnknown.
  bool sunlit(const Eigen::Vector3d& p, UtcTime t, const ExactShadow& exact) const;

 private:
  Atlas();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// What `helio info ATLAS` prints: opens and verifies the file (checksum included) and
/// returns {format_version, bundle_id, origin{lat_deg,lon_deg,h_m}, resolution_m,
/// extent{x_min,y_min,x_max,y_max}, z0_m, z_top_m, nx, ny, nz, mesh_top_z_m, step_s,
/// file_bytes, sha256, slots[{time (ISO 8601), sun_enu[3], azimuth_deg, elevation_deg,
/// shaded_fraction}]}. Throws InputError like Atlas::open.
nlohmann::json describe_atlas(const std::filesystem::path& file);

}  // namespace helio::shadow
