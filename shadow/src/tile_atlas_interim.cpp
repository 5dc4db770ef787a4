// INTERIM build_tile_atlas and gather_halo_mesh: the tile's own mesh only (no halo across
// tiles), over the tile's square. Only here so that the MPI run of a city's atlas
// (app/src/city_atlas_run.cpp) builds and can be tested while shadow/src/tile_atlas.cpp, the
// real per-slot halo, is written; delete this file when that one is merged.
#include "helio/mapping/errors.hpp"
#include "helio/shadow/city_atlas.hpp"
#include "helio/shadow/sun.hpp"

#include <algorithm>
#include <cmath>

namespace helio::shadow {
namespace {

const mapping::CityTile& find_tile(const mapping::CityManifest& city, const std::string& tile_id) {
  const auto it = std::find_if(city.tiles.begin(), city.tiles.end(),
                               [&](const mapping::CityTile& t) { return t.id == tile_id; });
  if (it == city.tiles.end()) throw RangeError("city atlas: no tile '" + tile_id + "' in the city");
  return *it;
}

/// The spacing of `times` when it is uniform (within 1 ms), else 0 (as AtlasData::step_s).
double uniform_step_s(const std::vector<UtcTime>& times) {
  constexpr double kStepToleranceS = 1e-3;
  if (times.size() < 2) return 0;
  const double step = times[1].unix_s - times[0].unix_s;
  for (std::size_t i = 2; i < times.size(); ++i) {
    if (std::abs(times[i].unix_s - times[i - 1].unix_s - step) > kStepToleranceS) return 0;
  }
  return step;
}

}  // namespace

AtlasData build_tile_atlas(const std::filesystem::path& city_dir, const mapping::CityManifest& city,
                           const std::string& tile_id, const std::vector<UtcTime>& times,
                           const TileAtlasOptions& options, const AtlasProgress& progress) {
  const mapping::CityTile& tile = find_tile(city, tile_id);
  const mapping::CityBundle bundle = mapping::load_bundle(city_dir / tile.file);
  std::vector<AtlasSlot> slots;
  slots.reserve(times.size());
  for (const UtcTime t : times) {
    const SunPosition sun =
        sun_position(tile.origin.lat_deg, tile.origin.lon_deg, tile.origin.h_m, t);
    slots.push_back({t, sun.direction_enu});
  }
  // The frame's origin is the square's centre, so the square is [-s/2, s/2]^2 in the frame.
  const double half = 0.5 * city.tile_size_m;
  AtlasGridOptions grid;
  grid.extent = Eigen::AlignedBox2d(Eigen::Vector2d(-half, -half), Eigen::Vector2d(half, half));
  grid.resolution_m = options.resolution_m;
  grid.top_margin_m = options.top_margin_m;
  Eigen::AlignedBox3d bbox = bundle.metadata.bbox;
  if (bbox.isEmpty()) bbox = Eigen::AlignedBox3d(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
  return build_atlas(bundle.mesh, bundle.metadata.bundle_id, tile.origin, bbox, slots, grid,
                     uniform_step_s(times), progress);
}

mapping::CityMesh gather_halo_mesh(const std::filesystem::path& city_dir,
                                   const mapping::CityManifest& city, const std::string& tile_id,
                                   const Eigen::Vector3d& /*sun_enu*/, double /*halo_cap_m*/) {
  return mapping::load_bundle(city_dir / find_tile(city, tile_id).file).mesh;
}

}  // namespace helio::shadow
