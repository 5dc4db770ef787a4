// The per-slot halo of a city tile and the tile's atlas (docs/city.md, "Shadows across tiles").
//
// A building can shade a cell of the square at height z >= ground only if the ray from the cell
// towards the sun meets it: a point q of the building shades the cell under q_xy - (q_z - z) d,
// d = (sx, sy) / sz, so its shadow on the cells lies in its footprint swept along -d by up to
// (top of the building - ground) |d| metres. The halo keeps a building when the bounding box of
// that swept footprint (a superset, so the test is conservative) meets the square, the sweep cut
// at halo_cap_m. Tiles are tested first with their bundle's bounding box (metadata only), then
// the buildings of the tiles that pass, each building once (by id).
#include "helio/shadow/city_atlas.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/mapping/geodesy.hpp"
#include "helio/mapping/georeference.hpp"
#include "helio/shadow/sun.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <optional>
#include <string>
#include <unordered_set>
#include <utility>
#include <vector>

namespace helio::shadow {

namespace fs = std::filesystem;

namespace {

/// Growth of every swept box, metres: the box test is a conservative filter, so a millimetre
/// more costs nothing and absorbs the rounding of the moves between frames (about 1e-9 m).
constexpr double kSweepSlackM = 1e-3;
/// Consecutive slot spacings that differ by less than this are one step, seconds.
constexpr double kUniformStepToleranceS = 1e-6;
/// Tiles whose square is farther than halo_cap_m plus this many tile sizes from the target's
/// square (in the CRS) are not read: a building reaches out of its owner's square by half its
/// width, so this holds every building narrower than two tile sizes.
constexpr double kBuildingReachTiles = 1.0;

const mapping::CityTile& find_tile(const mapping::CityManifest& city, const std::string& id) {
  for (const auto& t : city.tiles)
    if (t.id == id) return t;
  throw InputError("city atlas: the city has no tile \"" + id + "\"");
}

/// Can the shadow of anything inside `box` (target frame) fall on a point of `square` at or
/// above ground_z, for the sun `sun`, followed at most cap_m horizontally?
bool shadow_can_reach(const Eigen::AlignedBox3d& box, const Eigen::Vector3d& sun, double ground_z,
                      double cap_m, const Eigen::AlignedBox2d& square) {
  if (box.isEmpty() || !(sun.z() > 0)) return false;
  const double height = box.max().z() - ground_z;
  if (height < 0) return false;  // wholly below the cells: a shadow ray only climbs
  const Eigen::Vector2d d = sun.head<2>() / sun.z();
  const double slope = d.norm();
  Eigen::AlignedBox2d swept(box.min().head<2>(), box.max().head<2>());
  if (slope > 0) {
    const Eigen::Vector2d shift = -d / slope * std::min(height * slope, cap_m);
    swept.extend(swept.min() + shift);
    swept.extend(swept.max() + shift);
  }
  const Eigen::Vector2d slack = Eigen::Vector2d::Constant(kSweepSlackM);
  return Eigen::AlignedBox2d(swept.min() - slack, swept.max() + slack).intersects(square);
}

double checked_cap(double cap_m) {
  if (!(cap_m > 0)) {
    throw RangeError("city atlas: halo_cap_m must be a positive number of metres, got " +
                     std::to_string(cap_m));
  }
  return cap_m;
}

Eigen::AlignedBox3d moved_box(const Eigen::AlignedBox3d& box, const Eigen::Isometry3d& move) {
  Eigen::AlignedBox3d out;
  if (box.isEmpty()) return out;
  for (int c = 0; c < 8; ++c)
    out.extend(move * box.corner(static_cast<Eigen::AlignedBox3d::CornerType>(c)));
  return out;
}

/// A building of another tile, moved into the target's frame.
struct Piece {
  mapping::Building building;
  Eigen::AlignedBox3d box;
};

/// Another tile that may shade the target: its bundle's box in the target frame, and its
/// owned buildings once some slot needs them.
struct Neighbour {
  const mapping::CityTile* tile = nullptr;
  Eigen::AlignedBox3d box;
  std::optional<Eigen::Isometry3d> to_target;
  bool loaded = false;
  std::vector<Piece> pieces;
};

/// (neighbour index, piece index).
using PieceRef = std::pair<std::uint32_t, std::uint32_t>;

/// What the halo of one tile is chosen from: the tile's own bundle and the tiles around it.
/// Bundles are read only when a slot's sun lets one of their buildings reach the square.
class HaloSource {
 public:
  HaloSource(const fs::path& city_dir, const mapping::CityManifest& city,
             const std::string& tile_id, double cap_m)
      : cap_m_(checked_cap(cap_m)),
        city_dir_(city_dir),
        tile_(find_tile(city, tile_id)),
        own_(mapping::load_bundle_geometry(city_dir / tile_.file)),
        frame_(tile_.origin) {
    const mapping::Georeference to_frame(city.crs, tile_.origin);
    for (const auto corner : {Eigen::AlignedBox2d::BottomLeft, Eigen::AlignedBox2d::BottomRight,
                              Eigen::AlignedBox2d::TopLeft, Eigen::AlignedBox2d::TopRight}) {
      const Eigen::Vector2d c = tile_.bounds.corner(corner);
      square_.extend(to_frame.to_local(Eigen::Vector3d(c.x(), c.y(), tile_.origin.h_m)).head<2>());
    }
    // Every tile's frame origin is at the city's lowest vertex height, so z = 0 is the ground
    // of the city; the tile's own buildings lie on or above it up to the earth's curvature.
    ground_z_ = own_.metadata.bbox.isEmpty() ? 0.0 : std::min(0.0, own_.metadata.bbox.min().z());
    for (const auto& b : own_.buildings) seen_.insert(b.id);
    const double reach = cap_m + kBuildingReachTiles * city.tile_size_m;
    for (const auto& t : city.tiles) {
      if (t.id == tile_.id || t.bounds.exteriorDistance(tile_.bounds) > reach) continue;
      neighbours_.push_back(Neighbour{&t, {}, {}, false, {}});
    }
  }

  const mapping::CityTile& tile() const { return tile_; }
  const mapping::CityBundle& own() const { return own_; }
  const Eigen::AlignedBox2d& square() const { return square_; }
  double ground_z() const { return ground_z_; }

  /// The other tiles' buildings whose shadow can reach the square for `sun` (none when the sun
  /// is at or below the horizon).
  std::vector<PieceRef> select(const Eigen::Vector3d& sun) {
    std::vector<PieceRef> out;
    if (!(sun.z() > 0)) return out;
    for (std::size_t n = 0; n < neighbours_.size(); ++n) {
      Neighbour& nb = neighbours_[n];
      if (!nb.to_target) place(nb);
      if (!shadow_can_reach(nb.box, sun, ground_z_, cap_m_, square_)) continue;
      if (!nb.loaded) load(nb);
      for (std::size_t p = 0; p < nb.pieces.size(); ++p) {
        if (shadow_can_reach(nb.pieces[p].box, sun, ground_z_, cap_m_, square_)) {
          out.emplace_back(static_cast<std::uint32_t>(n), static_cast<std::uint32_t>(p));
        }
      }
    }
    return out;
  }

  /// The tile's own mesh followed by the selected pieces, each its own building index.
  mapping::CityMesh mesh(const std::vector<PieceRef>& selection) const {
    mapping::CityMesh m = own_.mesh;
    auto next_building = static_cast<std::uint32_t>(own_.buildings.size());
    for (const auto& [n, p] : selection) {
      const mapping::Building& b = neighbours_[n].pieces[p].building;
      const auto base = static_cast<std::uint32_t>(m.vertices.size());
      m.vertices.insert(m.vertices.end(), b.vertices.begin(), b.vertices.end());
      for (const auto& t : b.triangles) {
        m.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
        m.triangle_building.push_back(next_building);
      }
      ++next_building;
    }
    return m;
  }

  /// Highest vertex of the tile's own mesh and the selected pieces (ground_z if none).
  double top_z(const std::vector<PieceRef>& selection) const {
    double top = own_.metadata.bbox.isEmpty() ? ground_z_ : own_.metadata.bbox.max().z();
    for (const auto& v : own_.mesh.vertices) top = std::max(top, v.z());
    for (const auto& [n, p] : selection)
      top = std::max(top, neighbours_[n].pieces[p].box.max().z());
    return top;
  }

 private:
  /// The move into the target's frame and the neighbour's box there (its metadata only).
  void place(Neighbour& nb) {
    const mapping::BundleMetadata meta = mapping::load_bundle_metadata(city_dir_ / nb.tile->file);
    nb.to_target = mapping::LocalFrame(nb.tile->origin).transform_to(frame_);
    nb.box = moved_box(meta.bbox, *nb.to_target);
  }

  /// The neighbour's owned buildings not yet seen (by id), moved exactly into this frame.
  void load(Neighbour& nb) {
    mapping::CityBundle bundle = mapping::load_bundle_geometry(city_dir_ / nb.tile->file);
    const std::unordered_set<std::string> copies(bundle.metadata.neighbour_buildings.begin(),
                                                 bundle.metadata.neighbour_buildings.end());
    for (auto& b : bundle.buildings) {
      if (b.vertices.empty() || copies.count(b.id) || !seen_.insert(b.id).second) continue;
      Piece piece;
      piece.building = std::move(b);
      for (auto& v : piece.building.vertices) {
        v = *nb.to_target * v;
        piece.box.extend(v);
      }
      nb.pieces.push_back(std::move(piece));
    }
    nb.loaded = true;
  }

  double cap_m_;
  fs::path city_dir_;
  const mapping::CityTile& tile_;
  mapping::CityBundle own_;
  mapping::LocalFrame frame_;
  Eigen::AlignedBox2d square_;
  double ground_z_ = 0;
  std::unordered_set<std::string> seen_;
  std::vector<Neighbour> neighbours_;
};

/// The slots' common spacing, or 0 when there is one slot or the spacing is not uniform.
double uniform_step_s(const std::vector<UtcTime>& times) {
  if (times.size() < 2) return 0;
  const double step = times[1].unix_s - times[0].unix_s;
  for (std::size_t i = 2; i < times.size(); ++i) {
    if (std::abs(times[i].unix_s - times[i - 1].unix_s - step) > kUniformStepToleranceS) return 0;
  }
  return step;
}

void check_inputs(const std::vector<UtcTime>& times, const TileAtlasOptions& options) {
  if (times.empty()) throw RangeError("tile atlas: no slot times");
  for (std::size_t i = 1; i < times.size(); ++i) {
    if (!(times[i].unix_s > times[i - 1].unix_s)) {
      throw RangeError("tile atlas: slot times must be strictly increasing (slot " +
                       std::to_string(i) + ")");
    }
  }
  if (!(options.top_margin_m >= 0) || !std::isfinite(options.top_margin_m)) {
    throw RangeError("tile atlas: top_margin_m must be a non-negative number of metres, got " +
                     std::to_string(options.top_margin_m));
  }
  if (!(options.resolution_m > 0) || !std::isfinite(options.resolution_m)) {
    throw RangeError("tile atlas: resolution_m must be a positive number of metres, got " +
                     std::to_string(options.resolution_m));
  }
}

/// The tile's square rounded outwards to whole cells (multiples of the resolution).
Eigen::AlignedBox2d cell_aligned(const Eigen::AlignedBox2d& square, double res) {
  const Eigen::Vector2d lo = (square.min().array() / res).floor() * res;
  const Eigen::Vector2d hi = (square.max().array() / res).ceil() * res;
  return {lo, hi};
}

}  // namespace

mapping::CityMesh gather_halo_mesh(const fs::path& city_dir, const mapping::CityManifest& city,
                                   const std::string& tile_id, const Eigen::Vector3d& sun_enu,
                                   double halo_cap_m) {
  HaloSource source(city_dir, city, tile_id, halo_cap_m);
  return source.mesh(source.select(sun_enu));
}

AtlasData build_tile_atlas(const fs::path& city_dir, const mapping::CityManifest& city,
                           const std::string& tile_id, const std::vector<UtcTime>& times,
                           const TileAtlasOptions& options, const AtlasProgress& progress) {
  check_inputs(times, options);
  HaloSource source(city_dir, city, tile_id, options.halo_cap_m);
  const mapping::GeoPoint& origin = source.tile().origin;

  // Every slot's halo first: the volume's top must hold the union of them.
  std::vector<AtlasSlot> slots;
  std::vector<std::vector<PieceRef>> halos;
  std::vector<PieceRef> all;
  for (const UtcTime& t : times) {
    const SunPosition sun = sun_position(origin.lat_deg, origin.lon_deg, origin.h_m, t);
    slots.push_back({t, sun.direction_enu});
    halos.push_back(source.select(sun.direction_enu));
    all.insert(all.end(), halos.back().begin(), halos.back().end());
  }
  std::sort(all.begin(), all.end());
  all.erase(std::unique(all.begin(), all.end()), all.end());
  const double top_z = source.top_z(all);

  AtlasGridOptions grid_options;
  grid_options.extent = cell_aligned(source.square(), options.resolution_m);
  grid_options.resolution_m = options.resolution_m;
  grid_options.z0_m = source.ground_z();
  grid_options.top_m = std::max(0.0, top_z - source.ground_z()) + options.top_margin_m;

  AtlasData data;
  data.bundle_id = source.own().metadata.bundle_id;
  data.origin = origin;
  data.grid = make_grid(Eigen::AlignedBox3d(), grid_options);
  data.mesh_top_z_m = top_z;
  data.step_s = uniform_step_s(times);
  data.slots = slots;
  // Consecutive slots with the same halo share one rasteriser (its set-up copies the mesh and
  // checks every building for closedness).
  std::unique_ptr<ShadowRasterizer> raster;
  const std::vector<PieceRef>* raster_halo = nullptr;
  for (std::size_t i = 0; i < slots.size(); ++i) {
    if (!raster || *raster_halo != halos[i]) {
      raster = std::make_unique<ShadowRasterizer>(source.mesh(halos[i]), data.grid);
      raster_halo = &halos[i];
    }
    data.shadows.push_back(raster->compute(slots[i].sun_enu));
    if (progress) progress(i + 1, slots.size());
  }
  return data;
}

}  // namespace helio::shadow
