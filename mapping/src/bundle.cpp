// City bundles: import (read, validate, georeference, voxelise), write atomically, load.
#include "helio/mapping/bundle.hpp"

#include "helio/mapping/dem.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/mapping/files.hpp"
#include "helio/mapping/georeference.hpp"
#include "helio/mapping/importers.hpp"
#include "helio/mapping/mesh_export.hpp"
#include "helio/mapping/validation.hpp"

#include <octomap/OcTree.h>

#include <fstream>
#include <iostream>
#include <limits>
#include <set>
#include <sstream>

namespace helio::mapping {
namespace {

constexpr const char* kMetadataFile = "metadata.json";
constexpr const char* kBuildingsFile = "buildings.json";
constexpr const char* kMeshFile = "mesh.ply";
constexpr const char* kOccupancyFile = "occupancy.bt";
constexpr double kWeldToleranceM = 1e-4;
/// A vertex farther than this from the origin means a wrong CRS, metres (1000 km).
constexpr double kMaxDistanceFromOriginM = 1e6;
/// The voxeliser rounds its box outwards to blocks of this many cells (occupancy.hpp).
constexpr double kOcTreeBlockCells = 32;

nlohmann::json box_json(const Eigen::AlignedBox3d& b) {
  return {{"min", {b.min().x(), b.min().y(), b.min().z()}},
          {"max", {b.max().x(), b.max().y(), b.max().z()}}};
}

Eigen::AlignedBox3d box_from_json(const nlohmann::json& j) {
  const auto& mn = j.at("min");
  const auto& mx = j.at("max");
  return Eigen::AlignedBox3d(Eigen::Vector3d(mn.at(0), mn.at(1), mn.at(2)),
                             Eigen::Vector3d(mx.at(0), mx.at(1), mx.at(2)));
}

nlohmann::json read_json_file(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw InputError(file.string() + ": cannot open file");
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(file.string() + ": " + e.what());
  }
}

void progress(const std::string& what) { std::cerr << "helio: " << what << "\n"; }

}  // namespace

nlohmann::json metadata_to_json(const BundleMetadata& m) {
  nlohmann::json sources = nlohmann::json::array();
  for (const auto& s : m.sources) {
    sources.push_back({{"path", s.path}, {"sha256", s.sha256}, {"format", s.format}});
  }
  nlohmann::json j = {
      {"format_version", m.format_version},
      {"bundle_id", m.bundle_id},
      {"sources", sources},
      {"crs", m.crs},
      {"origin", {{"lat", m.origin.lat_deg}, {"lon", m.origin.lon_deg}, {"h", m.origin.h_m}}},
      {"frame", "local east-north-up metres about origin (x east, y true north, z up)"},
      {"bbox", box_json(m.bbox)},
      {"buildings", m.buildings},
      {"building_parts", m.building_parts},
      {"meshes", m.meshes},
      {"triangles", m.triangles},
      {"resolution", m.resolution_m},
      {"validation",
       {{"degenerate_triangles_dropped", m.validation.degenerate_triangles_dropped},
        {"duplicate_triangles_dropped", m.validation.duplicate_triangles_dropped},
        {"open_buildings", m.validation.open_buildings}}},
      {"warnings", m.warnings},
  };
  if (!m.neighbour_buildings.empty()) j["neighbour_buildings"] = m.neighbour_buildings;
  return j;
}

BundleMetadata metadata_from_json(const nlohmann::json& j) {
  BundleMetadata m;
  m.format_version = j.at("format_version").get<int>();
  if (m.format_version != kBundleFormatVersion) {
    throw InputError("bundle format version " + std::to_string(m.format_version) +
                     " is not supported (this program reads version " +
                     std::to_string(kBundleFormatVersion) + ")");
  }
  m.bundle_id = j.at("bundle_id").get<std::string>();
  for (const auto& s : j.at("sources")) {
    m.sources.push_back({s.at("path"), s.at("sha256"), s.at("format")});
  }
  m.crs = j.at("crs").get<std::string>();
  m.origin = {j.at("origin").at("lat"), j.at("origin").at("lon"), j.at("origin").at("h")};
  m.bbox = box_from_json(j.at("bbox"));
  m.buildings = j.at("buildings");
  m.building_parts = j.at("building_parts");
  m.meshes = j.at("meshes");
  m.triangles = j.at("triangles");
  m.resolution_m = j.at("resolution");
  const auto& v = j.at("validation");
  m.validation.degenerate_triangles_dropped = v.at("degenerate_triangles_dropped");
  m.validation.duplicate_triangles_dropped = v.at("duplicate_triangles_dropped");
  m.validation.open_buildings = v.at("open_buildings").get<std::vector<std::string>>();
  m.warnings = j.value("warnings", std::vector<std::string>{});
  m.neighbour_buildings = j.value("neighbour_buildings", std::vector<std::string>{});
  return m;
}

namespace {

/// The CRS a model is read in: the user's override, else the file's; CrsError when neither.
std::string source_crs(const SourceModel& model, const ImportOptions& options,
                       const std::string& file, const char* what) {
  const std::string crs = !options.crs_override.empty() ? options.crs_override : model.crs;
  if (crs.empty()) {
    throw CrsError(file + ": the " + what + " declares no CRS; give --crs EPSG:N");
  }
  check_source_coordinates(model, crs, file);
  return crs;
}

/// Records every source's digest, format and warnings in the metadata.
void record_sources(const std::vector<LoadedSource>& loaded, BundleMetadata& metadata) {
  for (const auto& l : loaded) {
    metadata.sources.push_back(l.info);
    for (const auto& w : l.model.warnings) metadata.warnings.push_back(w);
  }
}

/// The bounding box of a source's vertices, in its own coordinates.
Eigen::AlignedBox3d source_box(const SourceModel& model) {
  Eigen::AlignedBox3d box;
  for (const auto& b : model.buildings)
    for (const auto& v : b.vertices) box.extend(v);
  return box;
}

/// One origin for all sources: the centre of their geographic extents, at the lowest
/// default-origin height; the user's --origin for a local mesh.
GeoPoint common_origin(const std::vector<LoadedSource>& loaded, const ImportOptions& options) {
  if (options.origin && loaded.front().crs == "LOCAL") return *options.origin;
  double lat0 = 90, lat1 = -90, lon0 = 360, lon1 = -360;
  double h = std::numeric_limits<double>::infinity();
  for (const auto& l : loaded) {
    const GeoPoint o = l.crs == "LOCAL" ? *options.origin : default_origin(l.model, l.crs);
    const Eigen::AlignedBox3d box = source_box(l.model);
    const Eigen::Vector3d lo = box.min(), hi = box.max();
    const Georeference g(l.crs, o);
    for (const auto& c :
         {lo, hi, Eigen::Vector3d(lo.x(), hi.y(), 0), Eigen::Vector3d(hi.x(), lo.y(), 0)}) {
      const GeoPoint p = g.to_geographic(c);
      lat0 = std::min(lat0, p.lat_deg);
      lat1 = std::max(lat1, p.lat_deg);
      lon0 = std::min(lon0, p.lon_deg);
      lon1 = std::max(lon1, p.lon_deg);
    }
    h = std::min(h, o.h_m);
  }
  return {0.5 * (lat0 + lat1), 0.5 * (lon0 + lon1), h};
}

/// Moves every source's buildings into `out`, their vertices in the local frame about
/// `origin`. CrsError when a building lands absurdly far away (a wrong CRS).
void georeference_sources(std::vector<LoadedSource>& loaded, const GeoPoint& origin,
                          const ImportOptions& options, std::vector<Building>& out) {
  const Georeference common("EPSG:4326", origin);
  for (auto& l : loaded) {
    const Georeference g(l.crs, l.crs == "LOCAL" ? *options.origin : origin);
    for (auto& b : l.model.buildings) {
      for (auto& v : b.vertices) {
        v = common.geographic_to_local(g.to_geographic(v));
        if (!v.allFinite() || v.head<2>().norm() > kMaxDistanceFromOriginM) {
          std::ostringstream os;
          os << l.info.path << ": building '" << b.id
             << "' lies more than 1000 km from the origin in the " << l.crs
             << " interpretation; is the CRS right?";
          throw CrsError(os.str());
        }
      }
      out.push_back(std::move(b));
    }
  }
}

/// The bundle's box and counts from its cleaned buildings and merged mesh.
void count_content(CityBundle& bundle) {
  Eigen::AlignedBox3d box;
  for (const auto& v : bundle.mesh.vertices) box.extend(v);
  bundle.metadata.bbox = box;
  std::set<std::string> top_level;
  for (const auto& b : bundle.buildings) {
    top_level.insert(b.parent_id.empty() ? b.id : b.parent_id);
    bundle.metadata.building_parts += !b.parent_id.empty();
  }
  bundle.metadata.buildings = top_level.size();
  bundle.metadata.meshes = bundle.buildings.size();
  bundle.metadata.triangles = bundle.mesh.triangles.size();
}

/// Reads the terrain mesh like a source and brings it into the local frame about `origin`.
void add_terrain(const ImportRequest& request, const GeoPoint& origin, VoxelizeOptions& vo,
                 BundleMetadata& metadata) {
  progress("reading terrain " + request.terrain.string());
  SourceModel t = read_city_file(request.terrain, request.options);
  const std::string crs = source_crs(t, request.options, request.terrain.string(), "terrain");
  const Georeference common("EPSG:4326", origin);
  const Georeference g(crs, crs == "LOCAL" ? *request.options.origin : origin);
  for (auto& b : t.buildings) {
    for (auto& v : b.vertices) v = common.geographic_to_local(g.to_geographic(v));
    vo.terrain.push_back(std::move(b));
  }
  metadata.sources.push_back(
      {request.terrain.string(), sha256_file(request.terrain), t.format + " (terrain)"});
}

/// Reads a raster DEM (`--terrain`), refuses it unless it covers the buildings' footprint,
/// stands the extruded buildings (OSM: no ground of their own) on it and returns the
/// terrain as a mesh in the local frame over the footprint plus the voxeliser's margins.
std::vector<Building> stand_on_dem(const ImportRequest& request, const GeoPoint& origin,
                                   const std::vector<bool>& extruded,
                                   std::vector<Building>& buildings, BundleMetadata& metadata) {
  progress("reading terrain DEM " + request.terrain.string());
  const Dem dem(request.terrain, origin);
  Eigen::AlignedBox2d footprint;
  for (const auto& b : buildings)
    for (const auto& v : b.vertices) footprint.extend(v.head<2>());
  dem.check_covers(footprint);
  for (std::size_t i = 0; i < buildings.size(); ++i) {
    if (!extruded[i] || buildings[i].vertices.empty()) continue;
    double base = std::numeric_limits<double>::infinity();
    for (const auto& v : buildings[i].vertices) base = std::min(base, v.z());
    const double dz = dem.lowest_under(buildings[i]) - base;
    for (auto& v : buildings[i].vertices) v.z() += dz;
  }
  // The voxeliser maps the margin and rounds to 32-cell blocks; the mesh reaches beyond both.
  const double reach =
      request.voxelize.margin_m + kOcTreeBlockCells * request.voxelize.resolution_m;
  Eigen::AlignedBox2d box(footprint.min().array() - reach, footprint.max().array() + reach);
  // A city's tile maps its whole square (cover_xy): the terrain reaches over it too.
  if (!request.voxelize.cover_xy.isEmpty()) box.extend(request.voxelize.cover_xy);
  metadata.sources.push_back(
      {request.terrain.string(), sha256_file(request.terrain), "raster DEM (terrain)"});
  return {dem.mesh(box)};
}

/// The id: a digest of everything that determines the content (sources' digests, CRS,
/// origin, voxelisation and importer options, format version), 32 hex digits.
std::string bundle_id(const BundleMetadata& m, const VoxelizeOptions& vo,
                      const ImportOptions& options) {
  std::ostringstream id;
  id.precision(17);
  for (const auto& s : m.sources) id << s.sha256 << ';';
  id << m.crs << ';' << m.origin.lat_deg << ';' << m.origin.lon_deg << ';' << m.origin.h_m << ';'
     << vo.resolution_m << ';' << vo.air_above_m << ';' << vo.margin_m << ';' << vo.ground_z_m
     << ';' << (options.lod ? *options.lod : -1) << ';' << options.default_height_m << ';'
     << options.storey_height_m << ';' << (options.up_axis == UpAxis::kY ? 'y' : 'z') << ';'
     << kBundleFormatVersion;
  return sha256_hex(id.str()).substr(0, 32);
}

}  // namespace

LoadedSource read_source(const std::filesystem::path& path, const ImportOptions& options) {
  progress("reading " + path.string());
  LoadedSource l{read_city_file(path, options), "", {path.string(), sha256_file(path), ""}};
  l.crs = source_crs(l.model, options, l.info.path, "file");
  l.info.format = l.model.format;
  return l;
}

CityBundle import_city(const ImportRequest& request) {
  if (request.sources.empty()) throw InputError("no source files given");
  std::vector<LoadedSource> loaded;
  for (const auto& path : request.sources) loaded.push_back(read_source(path, request.options));
  return import_sources(std::move(loaded), request);
}

CityBundle import_sources(std::vector<LoadedSource> loaded, const ImportRequest& request) {
  if (loaded.empty()) throw InputError("no source files given");
  CityBundle bundle;
  record_sources(loaded, bundle.metadata);
  const GeoPoint origin =
      request.frame_origin ? *request.frame_origin : common_origin(loaded, request.options);
  // Per building: an extrusion (OSM) without ground surfaces of its own, to stand on a DEM.
  std::vector<bool> extruded;
  for (const auto& l : loaded)
    extruded.insert(extruded.end(), l.model.buildings.size(), l.model.format.rfind("OSM", 0) == 0);
  progress("georeferencing to the local frame");
  georeference_sources(loaded, origin, request.options, bundle.buildings);
  const bool raster = !request.terrain.empty() && is_raster_dem(request.terrain);
  std::vector<Building> dem_terrain;
  if (raster) {
    dem_terrain = stand_on_dem(request, origin, extruded, bundle.buildings, bundle.metadata);
  }
  bundle.metadata.crs = loaded.front().crs;
  bundle.metadata.origin = origin;

  std::vector<std::string> removed;
  clean_model(bundle.buildings, kWeldToleranceM, bundle.metadata.validation, removed);
  for (const auto& id : removed) {
    bundle.metadata.warnings.push_back("building '" + id + "' has no valid triangles; dropped");
  }
  if (bundle.buildings.empty()) throw InputError("no valid buildings in the sources");
  bundle.mesh = merge_buildings(bundle.buildings);
  count_content(bundle);
  bundle.metadata.resolution_m = request.voxelize.resolution_m;

  progress("voxelising " + std::to_string(bundle.metadata.triangles) + " triangles at " +
           std::to_string(request.voxelize.resolution_m) + " m");
  VoxelizeOptions vo = request.voxelize;
  if (raster) {
    vo.terrain = std::move(dem_terrain);
  } else if (!request.terrain.empty()) {
    add_terrain(request, origin, vo, bundle.metadata);
  }
  // Flat ground at the lowest building base: the origin's height (local z = 0); the
  // earth's curvature puts far bases slightly below it (2.6 m at 5.7 km), into the ground.
  vo.ground_z_m = 0.0;
  bundle.occupancy = std::make_shared<OccupancyMap>(voxelize(bundle.buildings, vo));
  bundle.metadata.bundle_id = bundle_id(bundle.metadata, vo, request.options);
  return bundle;
}

void write_bundle(const CityBundle& bundle, const std::filesystem::path& dir) {
  write_directory_atomically(dir, [&](const std::filesystem::path& tmp) {
    nlohmann::json buildings = nlohmann::json::array();
    std::size_t first = 0;
    for (const auto& b : bundle.buildings) {
      nlohmann::json jb = {
          {"id", b.id}, {"first_triangle", first}, {"triangles", b.triangles.size()}};
      if (!b.parent_id.empty()) jb["parent_id"] = b.parent_id;
      if (std::isfinite(b.height_m)) jb["height_m"] = b.height_m;
      if (b.storeys >= 0) jb["storeys"] = b.storeys;
      buildings.push_back(jb);
      first += b.triangles.size();
    }
    {
      std::ofstream out(tmp / kBuildingsFile);
      out << buildings.dump(1) << '\n';
      if (!out) throw InputError((tmp / kBuildingsFile).string() + ": write failed");
    }
    write_ply_mesh(bundle.mesh, tmp / kMeshFile);
    {
      std::ofstream out(tmp / kOccupancyFile, std::ios::binary);
      if (!bundle.occupancy->tree().writeBinaryConst(out) || !out) {
        throw InputError((tmp / kOccupancyFile).string() + ": write failed");
      }
    }
    std::ofstream out(tmp / kMetadataFile);
    out << metadata_to_json(bundle.metadata).dump(2) << '\n';
    if (!out) throw InputError((tmp / kMetadataFile).string() + ": write failed");
  });
}

BundleMetadata load_bundle_metadata(const std::filesystem::path& dir) {
  const auto file = dir / kMetadataFile;
  if (!std::filesystem::is_directory(dir)) {
    throw InputError(dir.string() + ": not a city bundle directory");
  }
  if (!std::filesystem::exists(file)) {
    throw InputError(dir.string() + ": not a city bundle (no " + kMetadataFile + ")");
  }
  try {
    return metadata_from_json(read_json_file(file));
  } catch (const nlohmann::json::exception& e) {
    throw InputError(file.string() + ": " + e.what());
  } catch (const InputError& e) {
    throw InputError(file.string() + ": " + e.what());
  }
}

CityBundle load_bundle_geometry(const std::filesystem::path& dir) {
  CityBundle bundle;
  bundle.metadata = load_bundle_metadata(dir);
  bundle.mesh = read_ply_mesh(dir / kMeshFile);
  if (bundle.mesh.triangles.size() != bundle.metadata.triangles) {
    throw InputError((dir / kMeshFile).string() + ": holds " +
                     std::to_string(bundle.mesh.triangles.size()) + " triangles, metadata says " +
                     std::to_string(bundle.metadata.triangles));
  }
  const auto buildings_file = dir / kBuildingsFile;
  try {
    const auto jb = read_json_file(buildings_file);
    for (const auto& b : jb) {
      Building building;
      building.id = b.at("id");
      building.parent_id = b.value("parent_id", "");
      building.height_m = b.value("height_m", std::numeric_limits<double>::quiet_NaN());
      building.storeys = b.value("storeys", -1);
      const std::size_t first = b.at("first_triangle"), count = b.at("triangles");
      if (first + count > bundle.mesh.triangles.size()) {
        throw InputError(buildings_file.string() + ": building '" + building.id +
                         "' refers to triangles beyond the mesh");
      }
      std::unordered_map<std::uint32_t, std::uint32_t> remap;
      for (std::size_t t = first; t < first + count; ++t) {
        TriangleIndices tri{};
        for (std::size_t k = 0; k < 3; ++k) {
          const std::uint32_t v = bundle.mesh.triangles[t][k];
          auto [it, inserted] =
              remap.emplace(v, static_cast<std::uint32_t>(building.vertices.size()));
          if (inserted) building.vertices.push_back(bundle.mesh.vertices[v]);
          tri[k] = it->second;
        }
        building.triangles.push_back(tri);
      }
      bundle.buildings.push_back(std::move(building));
    }
  } catch (const nlohmann::json::exception& e) {
    throw InputError(buildings_file.string() + ": " + e.what());
  }
  return bundle;
}

CityBundle load_bundle(const std::filesystem::path& dir) {
  CityBundle bundle = load_bundle_geometry(dir);
  const auto bt = dir / kOccupancyFile;
  auto tree = std::make_shared<octomap::OcTree>(bundle.metadata.resolution_m);
  std::ifstream in(bt, std::ios::binary);
  if (!in || !tree->readBinary(in)) {
    throw InputError(bt.string() + ": not a readable OctoMap binary tree");
  }
  bundle.occupancy = std::make_shared<OccupancyMap>(std::move(tree));
  return bundle;
}

}  // namespace helio::mapping
