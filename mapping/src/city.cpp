// A city of tiles: buildings assigned to grid squares by the centre of their footprint's box,
// each tile imported as a bundle in its own frame with the buildings of neighbours that reach
// in. CityGML/CityJSON sources are read whole (a file is about a tile); OSM files are streamed
// (stream_osm): a first pass keeps only each building's footprint points, then each tile
// streams the file again and builds only its own buildings and the neighbours reaching in.
#include "helio/mapping/city.hpp"

#include "helio/mapping/dem.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/mapping/files.hpp"
#include "helio/mapping/georeference.hpp"
#include "helio/mapping/importers.hpp"

#include <proj.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <set>
#include <sstream>

namespace helio::mapping {
namespace {

namespace fs = std::filesystem;
constexpr const char* kTilesDir = "tiles";
/// How far beyond its box a building is taken to reach, in voxels: a cell whose centre lies in
/// a neighbour square is occupied by a surface at most half a cell diagonal (0.87 cells)
/// away, so two cells include every building that can occupy a cell of the square.
constexpr double kReachCells = 2.0;

bool is_list_file(const fs::path& p) { return p.extension() == ".list" || p.extension() == ".txt"; }

std::vector<fs::path> read_list(const fs::path& list) {
  std::ifstream in(list);
  if (!in) throw InputError(list.string() + ": cannot open source list");
  std::vector<fs::path> out;
  std::string line;
  while (std::getline(in, line)) {
    line.erase(line.find_last_not_of(" \t\r") + 1);
    line.erase(0, line.find_first_not_of(" \t"));
    if (line.empty() || line.front() == '#') continue;
    const fs::path p(line);
    out.push_back(p.is_absolute() ? p : list.parent_path() / p);
  }
  if (out.empty()) throw InputError(list.string() + ": the source list names no files");
  return out;
}

/// True when PROJ knows `crs` as a projected CRS (or a compound one with a projected part).
bool is_projected(const std::string& crs) {
  PJ_CONTEXT* ctx = proj_context_create();
  proj_log_level(ctx, PJ_LOG_NONE);
  PJ* p = proj_create(ctx, crs.c_str());
  bool projected = false;
  if (p) {
    PJ* h = proj_get_type(p) == PJ_TYPE_COMPOUND_CRS ? proj_crs_get_sub_crs(ctx, p, 0) : p;
    projected = h && proj_get_type(h) == PJ_TYPE_PROJECTED_CRS;
    if (h && h != p) proj_destroy(h);
    proj_destroy(p);
  }
  proj_context_destroy(ctx);
  return projected;
}

/// One building with its parts: the meshes (source, index) and their horizontal box (CRS).
struct Unit {
  std::string id;
  std::vector<std::pair<std::size_t, std::size_t>> meshes;
  Eigen::AlignedBox2d box;
};

std::vector<Unit> group_buildings(const std::vector<LoadedSource>& sources) {
  std::map<std::string, Unit> units;
  for (std::size_t s = 0; s < sources.size(); ++s) {
    const auto& buildings = sources[s].model.buildings;
    for (std::size_t b = 0; b < buildings.size(); ++b) {
      const std::string key =
          buildings[b].parent_id.empty() ? buildings[b].id : buildings[b].parent_id;
      Unit& u = units[key];
      u.id = key;
      u.meshes.emplace_back(s, b);
      for (const auto& v : buildings[b].vertices) u.box.extend(Eigen::Vector2d(v.x(), v.y()));
    }
  }
  std::vector<Unit> out;
  for (auto& [key, u] : units)
    if (!u.box.isEmpty()) out.push_back(std::move(u));
  return out;
}

using TileKey = std::pair<long long, long long>;  // square indices along x and y

struct TilePlan {
  std::vector<std::size_t> owned, neighbours;  // indices into the units
};

std::string tile_id(const TileKey& k, double size) {
  std::ostringstream os;
  os << std::llround(static_cast<double>(k.first) * size) << '_'
     << std::llround(static_cast<double>(k.second) * size);
  return os.str();
}

/// The border rule: a building belongs to the square holding the centre of its footprint's
/// box (squares half-open, [x0, x0 + size)); it is voxelised in every square its box,
/// grown by kReachCells voxels, meets.
std::map<TileKey, TilePlan> plan_tiles(const std::vector<Unit>& units, double size,
                                       double reach_m) {
  std::map<TileKey, TilePlan> plan;
  auto index = [size](double c) { return static_cast<long long>(std::floor(c / size)); };
  for (std::size_t u = 0; u < units.size(); ++u) {
    const Eigen::Vector2d c = units[u].box.center();
    const TileKey owner{index(c.x()), index(c.y())};
    plan[owner].owned.push_back(u);
    const Eigen::Vector2d lo = units[u].box.min().array() - reach_m;
    const Eigen::Vector2d hi = units[u].box.max().array() + reach_m;
    for (long long i = index(lo.x()); i <= index(hi.x()); ++i)
      for (long long j = index(lo.y()); j <= index(hi.y()); ++j)
        if (TileKey{i, j} != owner) plan[{i, j}].neighbours.push_back(u);
  }
  return plan;
}

/// The digest of everything a tile is built from: its square, frame, the options and the
/// digests of the sources with a building in it.
std::string input_digest(const CityTile& t, const std::vector<std::string>& source_digests,
                         const CityImportRequest& r, const std::string& terrain_digest) {
  std::ostringstream os;
  os.precision(17);
  os << kCityFormatVersion << ';' << kBundleFormatVersion << ';' << t.id << ';' << r.tile_size_m
     << ';' << t.origin.lat_deg << ';' << t.origin.lon_deg << ';' << t.origin.h_m << ';'
     << r.voxelize.resolution_m << ';' << r.voxelize.air_above_m << ';' << r.voxelize.margin_m
     << ';' << (r.options.lod ? *r.options.lod : -1) << ';' << r.options.crs_override << ';'
     << r.options.default_height_m << ';' << r.options.storey_height_m;
  // Empty: digests as before these options existed.
  if (!r.tiling_crs.empty()) os << ";tiling " << r.tiling_crs;
  if (!terrain_digest.empty()) os << ";terrain " << terrain_digest;
  for (const auto& d : source_digests) os << ';' << d;
  return sha256_hex(os.str());
}

/// The tile's square in its own frame: the box of its four corners at the frame's height.
Eigen::AlignedBox2d square_in_frame(const Georeference& g, const Eigen::AlignedBox2d& square,
                                    double h) {
  Eigen::AlignedBox2d box;
  for (const auto corner : {Eigen::AlignedBox2d::BottomLeft, Eigen::AlignedBox2d::BottomRight,
                            Eigen::AlignedBox2d::TopLeft, Eigen::AlignedBox2d::TopRight}) {
    const Eigen::Vector2d c = square.corner(corner);
    box.extend(g.to_local(Eigen::Vector3d(c.x(), c.y(), h)).head<2>());
  }
  return box;
}

/// The WGS 84 UTM zone (EPSG:326zz north, 327zz south) of the centre of the sources' extent.
std::string utm_zone_of(const std::vector<LoadedSource>& sources, const std::string& crs) {
  const Georeference to_geo(crs, GeoPoint{0, 0, 0});
  Eigen::AlignedBox2d box;  // (lon, lat) degrees
  for (const auto& s : sources)
    for (const auto& b : s.model.buildings)
      for (const auto& v : b.vertices) {
        const GeoPoint g = to_geo.to_geographic(v);
        box.extend(Eigen::Vector2d(g.lon_deg, g.lat_deg));
      }
  if (box.isEmpty()) throw InputError("no buildings in the sources");
  constexpr double kUtmZoneWidthDeg = 6.0;
  const int zone = static_cast<int>(std::floor((box.center().x() + 180.0) / kUtmZoneWidthDeg)) + 1;
  return "EPSG:" + std::to_string((box.center().y() >= 0 ? 32600 : 32700) + zone);
}

/// Projects buildings from the geographic `crs` into the projected `utm` with PROJ, heights
/// kept.
void project_buildings(std::vector<Building>& buildings, const std::string& crs,
                       const std::string& utm) {
  const Georeference to_geo(crs, GeoPoint{0, 0, 0});
  PJ_CONTEXT* ctx = proj_context_create();
  proj_context_set_enable_network(ctx, 0);
  PJ* p = proj_create_crs_to_crs(ctx, "EPSG:4326", utm.c_str(), nullptr);
  if (!p) {
    proj_context_destroy(ctx);
    throw CrsError("PROJ cannot project WGS 84 to " + utm);
  }
  for (auto& b : buildings)
    for (auto& v : b.vertices) {
      const GeoPoint g = to_geo.to_geographic(v);
      const PJ_COORD r = proj_trans(p, PJ_FWD, proj_coord(g.lat_deg, g.lon_deg, 0, 0));
      v = Eigen::Vector3d(r.v[0], r.v[1], g.h_m);
    }
  proj_destroy(p);
  proj_context_destroy(ctx);
}

/// Reprojects buildings from `from` to the projected `to` with PROJ, heights kept: the tiling
/// CRS a request names. Coordinates in each CRS's own axis order, as the importers and
/// Georeference take them (docs/import.md, "Georeference").
void reproject_buildings(std::vector<Building>& buildings, const std::string& from,
                         const std::string& to) {
  PJ_CONTEXT* ctx = proj_context_create();
  proj_context_set_enable_network(ctx, 0);
  PJ* p = proj_create_crs_to_crs(ctx, from.c_str(), to.c_str(), nullptr);
  if (!p) {
    proj_context_destroy(ctx);
    throw CrsError("PROJ cannot reproject " + from + " to " + to);
  }
  for (auto& b : buildings)
    for (auto& v : b.vertices) {
      const PJ_COORD r = proj_trans(p, PJ_FWD, proj_coord(v.x(), v.y(), 0, 0));
      if (!std::isfinite(r.v[0]) || !std::isfinite(r.v[1])) {
        proj_destroy(p);
        proj_context_destroy(ctx);
        throw CrsError(b.id + ": a vertex has no position in " + to + " (reprojected from " + from +
                       ")");
      }
      v = Eigen::Vector3d(r.v[0], r.v[1], v.z());
    }
  proj_destroy(p);
  proj_context_destroy(ctx);
}

/// Brings buildings read in `from` into the city's CRS `to`: the request's tiling CRS, or the
/// UTM zone geographic sources are projected into.
void to_city_crs(std::vector<Building>& buildings, const std::string& from, const std::string& to,
                 const CityImportRequest& r) {
  if (!r.tiling_crs.empty()) {
    reproject_buildings(buildings, from, to);
  } else {
    project_buildings(buildings, from, to);
  }
}

/// Projects geographic sources (OSM's lon/lat) into the UTM zone of their centre so that they
/// can be tiled in metres; returns that CRS.
std::string project_to_utm(std::vector<LoadedSource>& sources, const std::string& crs) {
  const std::string utm = utm_zone_of(sources, crs);
  for (auto& s : sources) {
    project_buildings(s.model.buildings, crs, utm);
    s.crs = utm;
    s.model.crs = utm;
  }
  return utm;
}

/// True for the files read_city_file gives to the OSM reader by their name.
bool is_osm_name(const fs::path& p) {
  std::string n = p.filename().string();
  std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return std::tolower(c); });
  for (const char* ext : {".osm", ".pbf", ".osm.bz2", ".osm.gz"}) {
    const std::string e(ext);
    if (n.size() >= e.size() && n.compare(n.size() - e.size(), e.size(), e) == 0) return true;
  }
  return false;
}

/// How a source is held: whole, or streamed with only its buildings' ids (and, until the
/// tiles are planned, their footprint points) in memory.
struct SourceReading {
  bool streamed = false;
  std::string file_crs;  ///< The CRS the file's coordinates are in, before any projection.
};

/// Reads an OSM file as a footprint skeleton: each building's id, parent and bottom vertices
/// (the mesh's even vertices: read_osm puts a bottom and a top vertex in every column), so
/// the same boxes and lowest vertex as the whole mesh, without triangles or tops. Falls back
/// to reading whole when the file is not sorted.
LoadedSource read_skeleton(const fs::path& path, const ImportOptions& options,
                           SourceReading& reading) {
  std::cerr << "helio: streaming " << path.string() << " (first pass: footprints)\n";
  LoadedSource l{{}, "", {path.string(), sha256_file(path), ""}};
  auto keep_footprint = [&](Building&& b) {
    Building k;
    k.id = std::move(b.id);
    k.parent_id = std::move(b.parent_id);
    k.vertices.reserve(b.vertices.size() / 2);
    for (std::size_t i = 0; i < b.vertices.size(); i += 2) k.vertices.push_back(b.vertices[i]);
    l.model.buildings.push_back(std::move(k));
  };
  if (!stream_osm(path, options, nullptr, keep_footprint, &l.model)) {
    reading.streamed = false;
    return read_source(path, options);
  }
  reading.streamed = true;
  l.crs = options.crs_override.empty() ? l.model.crs : options.crs_override;
  l.info.format = l.model.format;
  return l;
}

/// The buildings of a streamed source with the given ids, by id, in the city's CRS.
std::map<std::string, Building> stream_buildings(const LoadedSource& source,
                                                 const SourceReading& reading,
                                                 const std::set<std::string>& ids,
                                                 const CityImportRequest& r) {
  std::vector<Building> got;
  const bool sorted = stream_osm(
      source.info.path, r.options, [&](const std::string& id) { return ids.count(id) > 0; },
      [&](Building&& b) { got.push_back(std::move(b)); }, nullptr);
  if (!sorted) throw InputError(source.info.path + ": the file changed while it was imported");
  if (reading.file_crs != source.crs) to_city_crs(got, reading.file_crs, source.crs, r);
  std::map<std::string, Building> out;
  for (auto& b : got) out.emplace(b.id, std::move(b));
  return out;
}

/// Imports one tile: the sources cut down to the tile's buildings, in the tile's frame.
/// Streamed sources are read again for just these buildings; `held` is set to the number of
/// buildings in memory while the tile is built (the whole sources' and the tile's streamed).
CityBundle build_tile(const std::vector<LoadedSource>& sources,
                      const std::vector<SourceReading>& readings, const std::vector<Unit>& units,
                      const TilePlan& plan, const CityTile& tile, const CityImportRequest& r,
                      std::size_t& held) {
  std::vector<std::set<std::string>> wanted(sources.size());
  for (const auto* list : {&plan.owned, &plan.neighbours})
    for (std::size_t u : *list)
      for (const auto& [s, b] : units[u].meshes)
        if (readings[s].streamed) wanted[s].insert(sources[s].model.buildings[b].id);
  std::vector<std::map<std::string, Building>> fetched(sources.size());
  held = 0;
  for (std::size_t s = 0; s < sources.size(); ++s) {
    if (!wanted[s].empty()) fetched[s] = stream_buildings(sources[s], readings[s], wanted[s], r);
    held += readings[s].streamed ? fetched[s].size() : sources[s].model.buildings.size();
  }
  std::vector<LoadedSource> cut(sources.size());
  std::vector<std::string> neighbour_ids;
  auto take = [&](std::size_t u, bool neighbour) {
    for (const auto& [s, b] : units[u].meshes) {
      const std::string& id = sources[s].model.buildings[b].id;
      if (readings[s].streamed) {
        const auto it = fetched[s].find(id);
        if (it == fetched[s].end())
          throw InputError(sources[s].info.path + ": " + id + " not found in the second pass");
        cut[s].model.buildings.push_back(std::move(it->second));
      } else {
        cut[s].model.buildings.push_back(sources[s].model.buildings[b]);
      }
      if (neighbour) neighbour_ids.push_back(id);
    }
  };
  for (std::size_t u : plan.owned) take(u, false);
  for (std::size_t u : plan.neighbours) take(u, true);
  fetched.clear();
  std::vector<LoadedSource> used;
  for (std::size_t s = 0; s < sources.size(); ++s) {
    if (cut[s].model.buildings.empty()) continue;
    cut[s].crs = sources[s].crs;
    cut[s].info = sources[s].info;
    cut[s].model.format = sources[s].model.format;
    cut[s].model.crs = sources[s].model.crs;
    used.push_back(std::move(cut[s]));
  }
  ImportRequest ir;
  ir.options = r.options;
  ir.voxelize = r.voxelize;
  ir.frame_origin = tile.origin;
  ir.terrain = r.terrain;
  const Georeference g(used.front().crs, tile.origin);
  ir.voxelize.cover_xy = square_in_frame(g, tile.bounds, tile.origin.h_m);
  CityBundle bundle = import_sources(std::move(used), ir);
  bundle.metadata.neighbour_buildings = std::move(neighbour_ids);
  return bundle;
}

/// The CRS the city is tiled in. With a tiling CRS in the request, every source is reprojected
/// into it. Otherwise all sources must share one CRS (CrsError when they differ); projected, it
/// is the city's; geographic sources are projected into the UTM zone of their centre.
std::string common_crs(std::vector<LoadedSource>& sources, const std::string& tiling) {
  if (!tiling.empty()) {
    if (!is_projected(tiling)) {
      throw CrsError("--crs " + tiling +
                     " is not a projected CRS PROJ knows; a city is tiled in metres");
    }
    for (auto& s : sources) {
      if (s.crs == "LOCAL") throw CrsError(s.info.path + ": a local mesh cannot be reprojected");
      if (s.crs == tiling) continue;
      reproject_buildings(s.model.buildings, s.crs, tiling);
      s.crs = tiling;
      s.model.crs = tiling;
    }
    return tiling;
  }
  const std::string crs = sources.front().crs;
  for (const auto& s : sources) {
    if (s.crs != crs) {
      throw CrsError(s.info.path + ": CRS " + s.crs + " differs from " + crs + " of " +
                     sources.front().info.path + "; a city is tiled in one CRS (or give --crs)");
    }
  }
  if (is_projected(crs)) return crs;
  if (crs == "LOCAL") throw CrsError("a local mesh cannot be tiled; give --crs EPSG:N");
  return project_to_utm(sources, crs);
}

/// Refuses a terrain that is not a raster DEM, has no CRS (CrsError) or does not cover the
/// buildings of the whole city (InputError naming the extent), before any tile is built;
/// returns the DEM's SHA-256 (empty without terrain).
std::string check_terrain(const CityImportRequest& r, const std::vector<Unit>& units,
                          const std::string& crs, double frame_h) {
  if (r.terrain.empty()) return "";
  if (!fs::is_regular_file(r.terrain) || !is_raster_dem(r.terrain)) {
    throw InputError("--terrain " + r.terrain.string() +
                     ": not a raster DEM GDAL reads; a city's terrain must be one (a terrain "
                     "mesh is for single bundles)");
  }
  Eigen::AlignedBox2d city;
  for (const auto& u : units) city.extend(u.box);
  const Georeference to_geo(crs, GeoPoint{0, 0, 0});
  const Eigen::Vector2d c = city.center();
  const GeoPoint origin = to_geo.to_geographic(Eigen::Vector3d(c.x(), c.y(), frame_h));
  const Dem dem(r.terrain, origin);
  dem.check_covers(square_in_frame(Georeference(crs, origin), city, frame_h));
  return sha256_file(r.terrain);
}

/// The old manifest, if `out` holds one that this program reads; empty otherwise.
CityManifest previous_manifest(const fs::path& out) {
  if (!is_city(out)) return {};
  try {
    return load_city_manifest(out);
  } catch (const InputError&) {
    return {};  // an unreadable manifest: every tile is rebuilt
  }
}

double lowest_vertex(const std::vector<LoadedSource>& sources) {
  double h = std::numeric_limits<double>::infinity();
  for (const auto& s : sources)
    for (const auto& b : s.model.buildings)
      for (const auto& v : b.vertices) h = std::min(h, v.z());
  return h;
}

/// The manifest entry of a planned tile, without its input digest.
CityTile describe_tile(const TileKey& key, const TilePlan& plan, const std::vector<Unit>& units,
                       const std::vector<LoadedSource>& sources, const Georeference& to_geo,
                       const CityImportRequest& r, double frame_h) {
  const double size = r.tile_size_m;
  CityTile t;
  t.id = tile_id(key, size);
  const Eigen::Vector2d lo(static_cast<double>(key.first) * size,
                           static_cast<double>(key.second) * size);
  t.bounds = Eigen::AlignedBox2d(lo, lo + Eigen::Vector2d::Constant(size));
  t.file = std::string(kTilesDir) + "/" + t.id;
  const Eigen::Vector2d c = t.bounds.center();
  t.origin = to_geo.to_geographic(Eigen::Vector3d(c.x(), c.y(), frame_h));
  t.buildings = plan.owned.size();
  std::set<std::size_t> used;
  for (const auto* list : {&plan.owned, &plan.neighbours})
    for (std::size_t u : *list)
      for (const auto& m : units[u].meshes) used.insert(m.first);
  for (std::size_t u : plan.neighbours) t.neighbour_meshes += units[u].meshes.size();
  for (std::size_t s : used) t.sources.push_back(sources[s].info.path);
  return t;
}

void check_request(const CityImportRequest& r, const fs::path& out) {
  if (!(r.tile_size_m >= kMinTileSizeM) || r.tile_size_m != std::floor(r.tile_size_m)) {
    std::ostringstream os;
    os << "tile size " << r.tile_size_m << " m is not a whole number of metres of at least "
       << kMinTileSizeM;
    throw RangeError(os.str());
  }
  if (fs::exists(out / "metadata.json")) {
    throw InputError(out.string() + " is a single bundle; a city needs its own directory");
  }
}

}  // namespace

std::vector<fs::path> expand_sources(const std::vector<fs::path>& args) {
  std::vector<fs::path> out;
  for (const auto& a : args) {
    if (fs::is_directory(a)) {
      std::vector<fs::path> files;
      for (const auto& e : fs::directory_iterator(a)) {
        const std::string name = e.path().filename().string();
        if (e.is_regular_file() && !name.empty() && name.front() != '.') files.push_back(e.path());
      }
      std::sort(files.begin(), files.end());
      if (files.empty()) throw InputError(a.string() + ": the directory holds no source files");
      out.insert(out.end(), files.begin(), files.end());
    } else if (!fs::exists(a)) {
      throw InputError(a.string() + ": no such file or directory");
    } else if (is_list_file(a)) {
      for (auto& p : read_list(a)) {
        if (!fs::is_regular_file(p))
          throw InputError(a.string() + ": lists " + p.string() + ", which is not a file");
        out.push_back(std::move(p));
      }
    } else {
      out.push_back(a);
    }
  }
  if (out.empty()) throw InputError("no source files given");
  return out;
}

CityImportResult import_tiled_city(const CityImportRequest& request, const fs::path& out) {
  check_request(request, out);
  CityImportResult result;
  std::vector<LoadedSource> sources;
  std::vector<SourceReading> readings;
  for (const auto& p : expand_sources(request.sources)) {
    SourceReading reading;
    sources.push_back(request.stream_osm && is_osm_name(p)
                          ? read_skeleton(p, request.options, reading)
                          : read_source(p, request.options));
    reading.file_crs = sources.back().crs;
    readings.push_back(reading);
    if (reading.streamed) ++result.streamed_sources;
  }
  CityManifest& m = result.manifest;
  m.crs = common_crs(sources, request.tiling_crs);
  m.tile_size_m = request.tile_size_m;
  m.resolution_m = request.voxelize.resolution_m;
  for (const auto& s : sources) m.sources.push_back(s.info);
  const std::vector<Unit> units = group_buildings(sources);
  if (units.empty()) throw InputError("no buildings in the sources");
  const auto plan =
      plan_tiles(units, request.tile_size_m, kReachCells * request.voxelize.resolution_m);

  const CityManifest old = previous_manifest(out);
  std::map<std::string, std::string> old_digests;
  for (const auto& t : old.tiles) old_digests[t.id] = t.input_digest;
  const Georeference to_geo(m.crs, GeoPoint{0, 0, 0});
  const double frame_h = lowest_vertex(sources);
  const std::string terrain_digest = check_terrain(request, units, m.crs, frame_h);
  // Planned: the streamed sources' footprints are no longer needed, only their ids.
  for (std::size_t s = 0; s < sources.size(); ++s)
    if (readings[s].streamed)
      for (auto& b : sources[s].model.buildings) b.vertices = {};
  fs::create_directories(out / kTilesDir);
  for (const auto& [key, tp] : plan) {
    CityTile t = describe_tile(key, tp, units, sources, to_geo, request, frame_h);
    std::vector<std::string> digests;
    for (const auto& s : sources)
      if (std::find(t.sources.begin(), t.sources.end(), s.info.path) != t.sources.end())
        digests.push_back(s.info.sha256);
    std::sort(digests.begin(), digests.end());
    t.input_digest = input_digest(t, digests, request, terrain_digest);
    const auto it = old_digests.find(t.id);
    const bool current = it != old_digests.end() && it->second == t.input_digest &&
                         fs::exists(out / t.file / "metadata.json");
    if (!current) {
      std::cerr << "helio: building tile " << t.id << "\n";
      std::size_t held = 0;
      write_bundle(build_tile(sources, readings, units, tp, t, request, held), out / t.file);
      result.max_buildings_held = std::max(result.max_buildings_held, held);
      ++result.tiles_rebuilt;
    }
    m.tiles.push_back(std::move(t));
  }
  // Tiles of an earlier import that the grid no longer has.
  std::set<std::string> keep;
  for (const auto& t : m.tiles) keep.insert(t.id);
  for (const auto& e : fs::directory_iterator(out / kTilesDir)) {
    if (!keep.count(e.path().filename().string())) fs::remove_all(e.path());
  }
  write_bytes_atomically(out / kCityManifestFile, city_manifest_to_json(m).dump(2) + "\n");
  return result;
}

bool is_city(const fs::path& dir) { return fs::is_regular_file(dir / kCityManifestFile); }

nlohmann::json city_manifest_to_json(const CityManifest& m) {
  nlohmann::json sources = nlohmann::json::array();
  for (const auto& s : m.sources) {
    sources.push_back({{"path", s.path}, {"sha256", s.sha256}, {"format", s.format}});
  }
  nlohmann::json tiles = nlohmann::json::array();
  for (const auto& t : m.tiles) {
    tiles.push_back(
        {{"id", t.id},
         {"bounds",
          {{"min", {t.bounds.min().x(), t.bounds.min().y()}},
           {"max", {t.bounds.max().x(), t.bounds.max().y()}}}},
         {"file", t.file},
         {"origin", {{"lat", t.origin.lat_deg}, {"lon", t.origin.lon_deg}, {"h", t.origin.h_m}}},
         {"buildings", t.buildings},
         {"neighbour_meshes", t.neighbour_meshes},
         {"sources", t.sources},
         {"input_digest", t.input_digest}});
  }
  return {{"format", "helio city"},
          {"format_version", m.format_version},
          {"crs", m.crs},
          {"tile_size", m.tile_size_m},
          {"grid_origin", {m.grid_origin.x(), m.grid_origin.y()}},
          {"resolution", m.resolution_m},
          {"border_rule",
           "a building belongs to the tile holding the centre of its footprint's box and is "
           "voxelised in every tile it reaches"},
          {"sources", sources},
          {"tiles", tiles}};
}

CityManifest city_manifest_from_json(const nlohmann::json& j) {
  CityManifest m;
  m.format_version = j.at("format_version").get<int>();
  if (m.format_version != kCityFormatVersion) {
    throw InputError("city format version " + std::to_string(m.format_version) +
                     " is not supported (this program reads version " +
                     std::to_string(kCityFormatVersion) + ")");
  }
  m.crs = j.at("crs").get<std::string>();
  m.tile_size_m = j.at("tile_size").get<double>();
  m.grid_origin = {j.at("grid_origin").at(0).get<double>(),
                   j.at("grid_origin").at(1).get<double>()};
  m.resolution_m = j.at("resolution").get<double>();
  for (const auto& s : j.at("sources"))
    m.sources.push_back({s.at("path"), s.at("sha256"), s.at("format")});
  for (const auto& jt : j.at("tiles")) {
    CityTile t;
    t.id = jt.at("id");
    const auto& b = jt.at("bounds");
    t.bounds = Eigen::AlignedBox2d(Eigen::Vector2d(b.at("min").at(0), b.at("min").at(1)),
                                   Eigen::Vector2d(b.at("max").at(0), b.at("max").at(1)));
    t.file = jt.at("file");
    t.origin = {jt.at("origin").at("lat"), jt.at("origin").at("lon"), jt.at("origin").at("h")};
    t.buildings = jt.at("buildings");
    t.neighbour_meshes = jt.at("neighbour_meshes");
    t.sources = jt.at("sources").get<std::vector<std::string>>();
    t.input_digest = jt.at("input_digest");
    m.tiles.push_back(std::move(t));
  }
  return m;
}

CityManifest load_city_manifest(const fs::path& dir) {
  const fs::path file = dir / kCityManifestFile;
  std::ifstream in(file);
  if (!in) throw InputError(file.string() + ": cannot open the city manifest");
  try {
    return city_manifest_from_json(nlohmann::json::parse(in));
  } catch (const nlohmann::json::exception& e) {
    throw InputError(file.string() + ": " + e.what());
  } catch (const InputError& e) {
    throw InputError(file.string() + ": " + e.what());
  }
}

}  // namespace helio::mapping
