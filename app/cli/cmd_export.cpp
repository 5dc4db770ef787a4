// helio export BUNDLE|CITY --out FILE [--3dtiles DIR]: the city mesh for any 3D viewer, and as
// a 3D Tiles 1.1 tileset (docs/gis.md). glTF outputs carry their georeference.
#include "command_registry.hpp"

#include "helio/app/city_export.hpp"
#include "helio/app/gis.hpp"
#include "helio/mapping/bundle.hpp"
#include "helio/mapping/city.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/mapping/mesh_export.hpp"

#include <cmath>
#include <iostream>
#include <map>

namespace helio::cli {
namespace {

void print_tileset(const std::string& dir, const app::TilesetSummary& s) {
  std::cout << "wrote 3D Tiles 1.1 tileset " << dir << "/tileset.json (" << s.tiles
            << " tile contents, " << s.buildings << " building meshes, " << s.triangles
            << " triangles)\n";
}

int export_bundle(const std::string& dir, const std::string& out, const std::string& tiles) {
  const auto bundle = mapping::load_bundle_geometry(dir);
  const auto& meta = bundle.metadata;
  const mapping::GltfGeoreference geo = app::gltf_georeference(meta.crs, meta.origin);
  if (!out.empty()) {
    std::vector<std::string> ids;
    ids.reserve(bundle.buildings.size());
    for (const auto& b : bundle.buildings) ids.push_back(b.id);
    mapping::export_city_mesh(bundle.mesh, ids, out, &geo);
    std::cout << "wrote " << out << " (" << meta.buildings << " buildings, " << meta.triangles
              << " triangles)\n";
  }
  if (!tiles.empty()) {
    const app::TilesetTile tile{meta.bundle_id.substr(0, 16), app::bundle_tileset_meshes(bundle)};
    print_tileset(tiles, app::write_tileset(tiles, meta.crs, meta.origin, {tile}));
  }
  return 0;
}

/// The city's meshes grouped by owning tile (attribute "tile"), with height_m added.
std::vector<app::TilesetTile> city_tiles(const app::CityExport& city) {
  std::map<std::string, app::TilesetTile> by_tile;
  for (const auto& m : city.meshes) {
    std::string tile;
    for (const auto& [k, v] : m.attributes)
      if (k == "tile") tile = std::get<std::string>(v);
    auto& t = by_tile[tile];
    t.id = tile;
    t.meshes.push_back(m);
    double lo = INFINITY, hi = -INFINITY;
    for (const auto& v : m.vertices) lo = std::min(lo, v.z()), hi = std::max(hi, v.z());
    t.meshes.back().attributes.emplace_back("height_m", m.vertices.empty() ? NAN : hi - lo);
  }
  std::vector<app::TilesetTile> out;
  for (auto& [id, t] : by_tile) out.push_back(std::move(t));
  return out;
}

int export_city(const std::string& dir, const std::string& frame_tile, const std::string& out,
                const std::string& tiles) {
  const app::CityExport city = app::city_export_meshes(dir, frame_tile);
  const std::string crs = mapping::load_city_manifest(dir).crs;
  const mapping::GltfGeoreference geo = app::gltf_georeference(crs, city.origin);
  if (!out.empty()) {
    mapping::export_meshes(city.meshes, out, &geo);
    std::size_t triangles = 0;
    for (const auto& m : city.meshes) triangles += m.triangles.size();
    std::cout << "wrote " << out << " (" << city.meshes.size() << " building meshes, " << triangles
              << " triangles, from " << city.tiles << " tiles, in the frame of tile "
              << city.frame_tile << " about lat " << city.origin.lat_deg << ", lon "
              << city.origin.lon_deg << ", h " << city.origin.h_m << " m)\n";
  }
  if (!tiles.empty())
    print_tileset(tiles, app::write_tileset(tiles, crs, city.origin, city_tiles(city)));
  return 0;
}

const RegisterCommand kExport([](CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "export",
      "Export the city mesh of a bundle or a whole city (.glb, .gltf, .ply, .obj) and/or a 3D "
      "Tiles 1.1 tileset");
  struct Args {
    std::string dir, out, frame_tile, tiles;
  };
  auto args = std::make_shared<Args>();
  cmd->add_option("bundle", args->dir, "City bundle or city directory (from helio import)")
      ->required();
  cmd->add_option("--out", args->out, "Output file; format from its extension");
  cmd->add_option("--3dtiles", args->tiles,
                  "Write a 3D Tiles 1.1 tileset (tileset.json, tiles/*.glb) into this directory");
  cmd->add_option("--frame-tile", args->frame_tile,
                  "A city's tile whose frame the mesh is written in (default: the central tile)");
  return [args]() {
    if (args->out.empty() && args->tiles.empty()) {
      throw RangeError("export: give --out FILE, --3dtiles DIR, or both");
    }
    if (mapping::is_city(args->dir)) {
      return export_city(args->dir, args->frame_tile, args->out, args->tiles);
    }
    return export_bundle(args->dir, args->out, args->tiles);
  };
});

}  // namespace
}  // namespace helio::cli
