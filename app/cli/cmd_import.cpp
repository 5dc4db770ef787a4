// helio import SOURCE... --out BUNDLE: real city models into a georeferenced city bundle.
#include "command_registry.hpp"
#include "number_list.hpp"

#include "helio/mapping/bundle.hpp"
#include "helio/mapping/city.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/mapping/importers.hpp"

#include <octomap/OcTree.h>

#include <chrono>
#include <iostream>
#include <sstream>

namespace helio::cli {
namespace {

mapping::GeoPoint parse_origin(const std::string& text) {
  const auto v = parse_number_list(text, "--origin", 2, 3);
  return {v[0], v[1], v.size() == 3 ? v[2] : 0.0};
}

/// `helio import --tile-size`: a city of tiles, rebuilding only tiles whose inputs changed.
template <class Args>
int import_city_of_tiles(const Args& args) {
  if (!args.origin.empty()) throw InputError("--origin is not supported with --tile-size");
  mapping::CityImportRequest req;
  for (const auto& s : args.sources) req.sources.emplace_back(s);
  req.tile_size_m = args.tile_size;
  req.tiling_crs = args.crs;  // a city: --crs is the CRS to tile in
  req.terrain = args.terrain;
  req.options.crs_override = args.source_crs;
  if (args.lod >= 0) req.options.lod = args.lod;
  req.options.default_height_m = args.default_height;
  req.options.storey_height_m = args.storey_height;
  req.voxelize.resolution_m = args.resolution;
  req.voxelize.air_above_m = args.air_above;
  req.voxelize.margin_m = args.margin;
  const auto t0 = std::chrono::steady_clock::now();
  const auto result = mapping::import_tiled_city(req, args.out);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const auto& m = result.manifest;
  std::size_t buildings = 0;
  for (const auto& t : m.tiles) buildings += t.buildings;
  std::cout << "city " << args.out << "\n"
            << "  crs        " << m.crs << "\n"
            << "  tiles      " << m.tiles.size() << " of " << m.tile_size_m << " m, rebuilt "
            << result.tiles_rebuilt << "\n"
            << "  buildings  " << buildings << "\n"
            << "  sources    " << m.sources.size() << " (" << result.streamed_sources
            << " streamed)\n"
            << "  held       at most " << result.max_buildings_held << " building meshes at once\n"
            << "  time       " << s << " s\n";
  return 0;
}

/// Without --tile-size: one bundle, as before cities existed.
template <class Args>
int import_one_bundle(const Args& args) {
  mapping::ImportRequest req;
  for (const auto& s : args.sources) req.sources.emplace_back(s);
  req.options.crs_override = args.source_crs.empty() ? args.crs : args.source_crs;
  if (args.lod >= 0) req.options.lod = args.lod;
  req.options.default_height_m = args.default_height;
  req.options.storey_height_m = args.storey_height;
  req.options.up_axis = args.up == "y" ? mapping::UpAxis::kY : mapping::UpAxis::kZ;
  if (!args.origin.empty()) req.options.origin = parse_origin(args.origin);
  req.voxelize.resolution_m = args.resolution;
  req.voxelize.air_above_m = args.air_above;
  req.voxelize.margin_m = args.margin;
  if (!args.terrain.empty()) req.terrain = args.terrain;
  const auto t0 = std::chrono::steady_clock::now();
  const auto bundle = mapping::import_city(req);
  mapping::write_bundle(bundle, args.out);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const auto& m = bundle.metadata;
  std::cout << "bundle " << args.out << " (" << m.bundle_id << ")\n"
            << "  buildings  " << m.buildings << " (" << m.building_parts << " building parts)\n"
            << "  triangles  " << m.triangles << " (" << m.validation.degenerate_triangles_dropped
            << " degenerate and " << m.validation.duplicate_triangles_dropped
            << " duplicate dropped)\n"
            << "  open       " << m.validation.open_buildings.size()
            << " buildings whose mesh is not closed (see metadata.json)\n"
            << "  crs        " << m.crs << "\n"
            << "  origin     lat " << m.origin.lat_deg << " lon " << m.origin.lon_deg << " h "
            << m.origin.h_m << " m\n"
            << "  extent     " << m.bbox.sizes().x() << " x " << m.bbox.sizes().y() << " x "
            << m.bbox.sizes().z() << " m\n"
            << "  voxels     " << m.resolution_m << " m, " << bundle.occupancy->tree().size()
            << " octree nodes\n"
            << "  time       " << s << " s\n";
  for (const auto& w : m.warnings) std::cerr << "helio: warning: " << w << "\n";
  return 0;
}

const RegisterCommand kImport([](CLI::App& app) {
  auto* cmd =
      app.add_subcommand("import", "Import city models into a city bundle (mesh + OctoMap)");
  struct Args {
    std::vector<std::string> sources;
    std::string out, crs, source_crs, origin, up = "z", terrain;
    double resolution = 1.0, default_height = 10.0, storey_height = 3.0, air_above = 50.0,
           margin = 20.0;
    int lod = -1;
    double tile_size = 0;  // 0: one bundle; else a city of tiles (docs/city.md)
  };
  auto args = std::make_shared<Args>();
  cmd->add_option("sources", args->sources, "City files: " + mapping::supported_formats_text())
      ->required();
  cmd->add_option("--out", args->out, "Bundle directory to write (replaced atomically)")
      ->required();
  cmd->add_option("--resolution", args->resolution, "Voxel size, metres")->capture_default_str();
  cmd->add_option("--crs", args->crs,
                  "One bundle: the sources' CRS as EPSG:N, overriding the files'. With "
                  "--tile-size: the projected CRS to tile in, sources reprojected (docs/city.md)");
  cmd->add_option("--source-crs", args->source_crs,
                  "The sources' CRS as EPSG:N, overriding the files' (as --crs does for one "
                  "bundle)");
  cmd->add_option("--lod", args->lod,
                  "Level of detail to read (CityGML/CityJSON); default highest");
  cmd->add_option("--default-height", args->default_height,
                  "OSM: height of buildings without height tags, metres")
      ->capture_default_str();
  cmd->add_option("--storey-height", args->storey_height, "OSM: metres per building:levels storey")
      ->capture_default_str();
  cmd->add_option("--origin", args->origin, "Mesh files: lat,lon[,h] of the mesh's (0,0,0)");
  cmd->add_option("--up", args->up, "Mesh files: up axis, z or y")
      ->check(CLI::IsMember({"z", "y"}))
      ->capture_default_str();
  cmd->add_option(
      "--terrain", args->terrain,
      "Terrain: a raster DEM GDAL reads (GeoTIFF) or a mesh, instead of the flat ground at the "
      "lowest base (docs/import.md, \"Terrain\")");
  cmd->add_option("--air-above", args->air_above, "Free air mapped above the highest roof, metres")
      ->capture_default_str();
  cmd->add_option("--margin", args->margin, "Free air mapped around the footprint, metres")
      ->capture_default_str();
  cmd->add_option("--tile-size", args->tile_size,
                  "Write a city of square tiles this many metres wide (sources may then also be "
                  "directories or .list files); see docs/city.md");
  return [args]() {
    if (args->tile_size > 0) return import_city_of_tiles(*args);
    return import_one_bundle(*args);
  };
});

}  // namespace
}  // namespace helio::cli
