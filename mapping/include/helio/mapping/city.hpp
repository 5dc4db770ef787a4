// A city of tiles: a manifest and one bundle per grid square of the sources' projected CRS.
//
//   CITY/city.json          manifest: CRS, tile size, grid origin, sources (path, SHA-256),
//                           tiles (id, bounds, file, frame origin, counts, input digest)
//   CITY/tiles/<id>/        one normal city bundle per tile, in its own local frame
//
// The border rule, the manifest and the geodesy of the tile frames: docs/city.md.
#pragma once

#include "helio/mapping/bundle.hpp"

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>
#include <vector>

namespace helio::mapping {

inline constexpr int kCityFormatVersion = 1;
inline constexpr const char* kCityManifestFile = "city.json";

struct CityTile {
  std::string id;              ///< "<x0>_<y0>": the square's south-west corner, CRS metres.
  Eigen::AlignedBox2d bounds;  ///< The grid square [x0, x0 + size) x [y0, y0 + size), CRS.
  std::string file;            ///< The tile's bundle directory, relative to the city.
  GeoPoint origin;             ///< Origin of the tile's local frame (the square's centre).
  std::size_t buildings = 0;   ///< Buildings this tile owns (a Building with parts counts once).
  std::size_t neighbour_meshes = 0;  ///< Meshes of other tiles' buildings that reach in.
  std::vector<std::string> sources;  ///< Paths of the sources with a building here.
  std::string input_digest;          ///< SHA-256 of everything the tile is built from.
};

struct CityManifest {
  int format_version = kCityFormatVersion;
  std::string crs;
  double tile_size_m = 0;
  Eigen::Vector2d grid_origin = Eigen::Vector2d::Zero();  ///< CRS point where squares start.
  double resolution_m = 0;
  std::vector<SourceFileInfo> sources;
  std::vector<CityTile> tiles;
};

/// What `helio import --tile-size` takes.
struct CityImportRequest {
  std::vector<std::filesystem::path> sources;  ///< Files, directories or list files.
  ImportOptions options;
  VoxelizeOptions voxelize;
  double tile_size_m = 1000.0;  ///< Whole metres, at least kMinTileSizeM.
  /// Stream OSM files (read them in blocks, one pass for footprints, one per tile for its
  /// buildings) instead of reading them whole; unsorted OSM files are read whole regardless.
  bool stream_osm = true;
  /// The projected CRS to tile in ("EPSG:N", `helio import --crs`), every source reprojected
  /// into it with PROJ; empty: the sources' common CRS, or a UTM zone for geographic ones.
  /// Not options.crs_override, which is the CRS of sources whose files name none.
  std::string tiling_crs;
  /// A raster DEM (`--terrain`) every tile stands on: OSM extrusions put on it, CityGML and
  /// CityJSON keep their ground, the ground of every tile's square from it. Empty: flat.
  std::filesystem::path terrain;
};

inline constexpr double kMinTileSizeM = 50.0;

/// What an import did: tiles in the city and tiles written by this run.
struct CityImportResult {
  CityManifest manifest;
  std::size_t tiles_rebuilt = 0;
  std::size_t streamed_sources = 0;  ///< Sources read by streaming (OSM files).
  /// The most building meshes (Building objects with triangles) in memory at once while a
  /// tile was built: all of every source read whole, plus the streamed sources' buildings of
  /// that one tile (owned and reaching in). 0 when no tile was rebuilt.
  std::size_t max_buildings_held = 0;
};

/// Source arguments to files: a directory gives its regular, non-hidden files (sorted); a
/// file ending ".list" or ".txt" gives the paths listed in it, one a line (relative to the
/// list's directory; blank lines and lines starting '#' skipped); anything else is a source.
/// Throws InputError naming an argument that does not exist or a list that names none.
std::vector<std::filesystem::path> expand_sources(const std::vector<std::filesystem::path>& args);

/// Imports the sources as a city into `out` (created if missing). Tiles whose input digest is
/// unchanged from the manifest already there are kept as they are; tiles no longer in the
/// grid are removed; the manifest is written last, atomically. Throws CrsError when the
/// sources are not in one CRS and no tiling CRS is given, or cannot be reprojected into
/// it or the terrain DEM has none, InputError when the DEM does not cover the city's
/// buildings, RangeError for a bad tile size.
CityImportResult import_tiled_city(const CityImportRequest& request,
                                   const std::filesystem::path& out);

/// True when `dir` holds a city manifest.
bool is_city(const std::filesystem::path& dir);
/// Reads CITY/city.json; throws InputError naming the file at fault.
CityManifest load_city_manifest(const std::filesystem::path& dir);
nlohmann::json city_manifest_to_json(const CityManifest& manifest);
CityManifest city_manifest_from_json(const nlohmann::json& j);

}  // namespace helio::mapping
