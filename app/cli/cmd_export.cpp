// helio export BUNDLE|CITY --out FILE: the city mesh for any 3D viewer.
#include "command_registry.hpp"

#include "helio/app/city_export.hpp"
#include "helio/mapping/bundle.hpp"
#include "helio/mapping/city.hpp"
#include "helio/mapping/mesh_export.hpp"

#include <iostream>

namespace helio::cli {
namespace {

int export_bundle(const std::string& dir, const std::string& out) {
  const auto bundle = mapping::load_bundle_geometry(dir);
  std::vector<std::string> ids;
  ids.reserve(bundle.buildings.size());
  for (const auto& b : bundle.buildings) ids.push_back(b.id);
  mapping::export_city_mesh(bundle.mesh, ids, out);
  std::cout << "wrote " << out << " (" << bundle.metadata.buildings << " buildings, "
            << bundle.metadata.triangles << " triangles)\n";
  return 0;
}

int export_city(const std::string& dir, const std::string& frame_tile, const std::string& out) {
  const app::CityExport city = app::city_export_meshes(dir, frame_tile);
  mapping::export_meshes(city.meshes, out);
  std::size_t triangles = 0;
  for (const auto& m : city.meshes) triangles += m.triangles.size();
  std::cout << "wrote " << out << " (" << city.meshes.size() << " building meshes, " << triangles
            << " triangles, from " << city.tiles << " tiles, in the frame of tile "
            << city.frame_tile << " about lat " << city.origin.lat_deg << ", lon "
            << city.origin.lon_deg << ", h " << city.origin.h_m << " m)\n";
  return 0;
}

const RegisterCommand kExport([](CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "export", "Export the city mesh of a bundle or a whole city (.glb, .gltf, .ply, .obj)");
  struct Args {
    std::string dir, out, frame_tile;
  };
  auto args = std::make_shared<Args>();
  cmd->add_option("bundle", args->dir, "City bundle or city directory (from helio import)")
      ->required();
  cmd->add_option("--out", args->out, "Output file; format from its extension")->required();
  cmd->add_option("--frame-tile", args->frame_tile,
                  "A city's tile whose frame the mesh is written in (default: the central tile)");
  return [args]() {
    if (mapping::is_city(args->dir)) return export_city(args->dir, args->frame_tile, args->out);
    return export_bundle(args->dir, args->out);
  };
});

}  // namespace
}  // namespace helio::cli
