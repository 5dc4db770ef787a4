// City bundle: a directory holding one imported city, written atomically.
//
//   metadata.json   format version, id, sources with SHA-256, CRS, origin, bbox, counts
//   buildings.json  per building: id, parent id, attributes, triangle range
//   mesh.ply        binary PLY, local ENU metres, per-face property building (index)
//   occupancy.bt    OctoMap binary tree, buildings solid
#pragma once

#include "helio/mapping/city_model.hpp"
#include "helio/mapping/occupancy.hpp"

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace helio::mapping {

inline constexpr int kBundleFormatVersion = 1;

struct SourceFileInfo {
  std::string path;    ///< As given on the command line.
  std::string sha256;  ///< Hex digest of the file's bytes.
  std::string format;  ///< e.g. "CityGML 2.0".
};

struct BundleMetadata {
  int format_version = kBundleFormatVersion;
  std::string bundle_id;  ///< SHA-256 over the sources' digests, the options and the mesh.
  std::vector<SourceFileInfo> sources;
  std::string crs;
  GeoPoint origin;
  Eigen::AlignedBox3d bbox;        ///< Of the buildings, local metres.
  std::size_t buildings = 0;       ///< Buildings (a Building with parts counts once).
  std::size_t building_parts = 0;  ///< BuildingParts, each its own mesh under its parent.
  std::size_t meshes = 0;  ///< Entries of CityBundle::buildings (buildings with geometry + parts).
  std::size_t triangles = 0;
  double resolution_m = 1.0;
  ValidationReport validation;
  std::vector<std::string> warnings;
  /// A city's tile only: ids of the meshes that belong to another tile and are here because
  /// they reach into this one (docs/city.md, "The border rule"); written only when not empty.
  std::vector<std::string> neighbour_buildings;
};

/// An imported city in memory.
struct CityBundle {
  BundleMetadata metadata;
  std::vector<Building> buildings;  ///< Local ENU metres.
  CityMesh mesh;
  std::shared_ptr<OccupancyMap> occupancy;
};

/// What `helio import` takes.
struct ImportRequest {
  std::vector<std::filesystem::path> sources;
  ImportOptions options;
  VoxelizeOptions voxelize;
  std::filesystem::path terrain;  ///< Optional terrain mesh; empty: flat ground at lowest base.
  /// Origin of the local frame; unset: the centre of the sources' geographic extent at the
  /// height of their lowest vertex. A city's tiles set it to the tile's centre.
  std::optional<GeoPoint> frame_origin;
};

/// One source file as read: its model, the CRS it is read in, and its record (path, digest).
struct LoadedSource {
  SourceModel model;
  std::string crs;
  SourceFileInfo info;
};

/// Reads one source as import_city does: reader chosen by content, CRS from the options'
/// override or the file (CrsError when neither), coordinates checked (RangeError).
LoadedSource read_source(const std::filesystem::path& path, const ImportOptions& options);

/// import_city on sources already read (a city's tiles import subsets of them); the
/// request's sources and options.crs_override are not read again.
CityBundle import_sources(std::vector<LoadedSource> sources, const ImportRequest& request);

/// Reads, validates, georeferences and voxelises the sources into a bundle in memory.
CityBundle import_city(const ImportRequest& request);

/// Writes the bundle to `dir` atomically (temporary sibling directory, then rename);
/// an existing `dir` is replaced only when the new one is complete.
void write_bundle(const CityBundle& bundle, const std::filesystem::path& dir);

/// Loads a bundle written by write_bundle; throws InputError naming the file at fault.
CityBundle load_bundle(const std::filesystem::path& dir);

/// Loads metadata, buildings and mesh but not the occupancy map (left null): what shadows and
/// exports need, without the octree's memory.
CityBundle load_bundle_geometry(const std::filesystem::path& dir);

/// Reads only metadata.json.
BundleMetadata load_bundle_metadata(const std::filesystem::path& dir);

/// The metadata as written to metadata.json (and printed by `helio info --json`).
nlohmann::json metadata_to_json(const BundleMetadata& metadata);
BundleMetadata metadata_from_json(const nlohmann::json& j);

}  // namespace helio::mapping
