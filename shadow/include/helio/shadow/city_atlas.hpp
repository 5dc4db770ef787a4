// The shadow atlas of a city of tiles (docs/city.md, "The atlas of a city").
//
//   ATLASDIR/atlas.json                         manifest, written last, atomically
//   ATLASDIR/tiles/<tile id>/<first>_<count>.atlas
//                                               one work unit: a normal atlas file (atlas.hpp)
//                                               of one tile for slots first .. first+count-1
//
// A unit's atlas is in its tile's own frame and covers the tile's whole square; it counts every
// building of every tile whose shadow can reach the square at each slot (the per-slot halo).
#pragma once

#include "helio/mapping/city.hpp"
#include "helio/shadow/atlas.hpp"
#include "helio/shadow/time.hpp"

#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace helio::shadow {

inline constexpr int kCityAtlasFormatVersion = 1;
inline constexpr const char* kCityAtlasManifestFile = "atlas.json";

/// One work unit: a tile and a run of consecutive slots, and the file it was written to.
struct CityAtlasUnit {
  std::string tile_id;
  std::size_t first_slot = 0;  ///< Index into CityAtlasManifest::slot_times.
  std::size_t slot_count = 0;
  std::string file;    ///< Relative to ATLASDIR: "tiles/<tile id>/<first>_<count>.atlas".
  std::string sha256;  ///< Of the file's bytes.
  std::uint64_t bytes = 0;
  double cpu_s = 0;  ///< CPU time of the process (all its threads) over the unit, seconds.
};

/// What ATLASDIR/atlas.json holds.
struct CityAtlasManifest {
  int format_version = kCityAtlasFormatVersion;
  std::string city_digest;  ///< SHA-256 of the city's city.json the atlas was built from.
  std::string crs;          ///< The city's CRS.
  double tile_size_m = 0;
  double step_s = 0;                ///< Slot spacing, seconds.
  std::vector<UtcTime> slot_times;  ///< Daylight slots of the city, strictly increasing.
  double resolution_m = 1.0;        ///< Cell edge, metres.
  double halo_cap_m = 0;            ///< Farthest a shadow is followed into another tile, metres.
  std::vector<CityAtlasUnit> units;
};

/// Options of a tile's atlas.
struct TileAtlasOptions {
  double resolution_m = 1.0;   ///< Cell edge, metres, > 0.
  double top_margin_m = 10.0;  ///< Volume top = highest building in the halo + this, metres.
  double halo_cap_m = 3000.0;  ///< Shadows are followed at most this far horizontally, metres.
};

/// Atlas of tile `tile_id` of the city in `city_dir` (manifest `city`) at `times`: the grid
/// covers the tile's square in the tile's frame; per slot, the meshes of every tile whose
/// buildings' shadows can reach the square (up to halo_cap_m) are moved exactly into the tile's
/// frame (mapping::LocalFrame::transform_to) and rasterised with the tile's own. Sun vectors are
/// computed at the tile's origin. Memory: the tile plus its halo.
AtlasData build_tile_atlas(const std::filesystem::path& city_dir, const mapping::CityManifest& city,
                           const std::string& tile_id, const std::vector<UtcTime>& times,
                           const TileAtlasOptions& options = {},
                           const AtlasProgress& progress = {});

/// The meshes whose shadows can reach tile `tile_id`'s square for the sun direction `sun_enu`
/// (unit vector towards the sun, in the tile's frame), up to halo_cap_m horizontally: the tile's
/// own mesh and those of the other tiles' buildings that can shade the square, moved exactly
/// into the tile's frame, each building once. The one place that decides the halo: the atlas
/// (build_tile_atlas) and the exact point test of a city (`helio query CITY --exact`) use it.
/// Sun at or below the horizon: the tile's own mesh only.
mapping::CityMesh gather_halo_mesh(const std::filesystem::path& city_dir,
                                   const mapping::CityManifest& city, const std::string& tile_id,
                                   const Eigen::Vector3d& sun_enu, double halo_cap_m);

nlohmann::json city_atlas_manifest_to_json(const CityAtlasManifest& manifest);
/// Throws InputError naming the field at fault.
CityAtlasManifest city_atlas_manifest_from_json(const nlohmann::json& j);
/// True when `dir` holds ATLASDIR/atlas.json.
bool is_city_atlas(const std::filesystem::path& dir);
/// Reads ATLASDIR/atlas.json; throws InputError naming the file and the problem.
CityAtlasManifest load_city_atlas_manifest(const std::filesystem::path& dir);
/// Writes ATLASDIR/atlas.json atomically (temporary sibling, then rename).
void write_city_atlas_manifest(const CityAtlasManifest& manifest, const std::filesystem::path& dir);

}  // namespace helio::shadow
