// helio info BUNDLE|ATLAS [--json]: describe a city bundle or a shadow atlas.
#include "command_registry.hpp"

#include "helio/mapping/bundle.hpp"
#include "helio/mapping/city.hpp"
#include "helio/shadow/atlas.hpp"

#include <nlohmann/json.hpp>

#include <filesystem>
#include <iomanip>
#include <iostream>

namespace helio::cli {
namespace {

void print_bundle(const mapping::BundleMetadata& m) {
  std::cout << "city bundle " << m.bundle_id << " (format " << m.format_version << ")\n";
  for (const auto& s : m.sources) {
    std::cout << "  source     " << s.path << " [" << s.format << "] sha256 " << s.sha256 << "\n";
  }
  std::cout << "  crs        " << m.crs << "\n"
            << "  origin     lat " << m.origin.lat_deg << " lon " << m.origin.lon_deg << " h "
            << m.origin.h_m << " m\n"
            << "  bbox       [" << m.bbox.min().transpose() << "] .. [" << m.bbox.max().transpose()
            << "] m (local ENU)\n"
            << "  buildings  " << m.buildings << " (" << m.building_parts << " building parts)\n"
            << "  triangles  " << m.triangles << "\n"
            << "  open       " << m.validation.open_buildings.size() << "\n"
            << "  resolution " << m.resolution_m << " m\n";
}

void print_atlas(const nlohmann::json& a) {
  std::cout << "shadow atlas (checksum verified)\n";
  for (const auto& [key, value] : a.items()) {
    if (key == "slots") continue;
    std::cout << "  " << key << ": " << value.dump() << "\n";
  }
  std::cout << "  slots (" << a.at("slots").size() << "):\n";
  for (const auto& s : a.at("slots")) {
    std::cout << "    " << s.at("time").get<std::string>() << "  azimuth "
              << s.at("azimuth_deg").get<double>() << " deg, elevation "
              << s.at("elevation_deg").get<double>() << " deg, shaded "
              << 100.0 * s.at("shaded_fraction").get<double>() << " %\n";
  }
}

void print_city(const mapping::CityManifest& m) {
  std::cout << "city of " << m.tiles.size() << " tiles of " << m.tile_size_m << " m (format "
            << m.format_version << ")\n"
            << "  crs        " << m.crs << "\n"
            << "  resolution " << m.resolution_m << " m\n";
  for (const auto& s : m.sources) {
    std::cout << "  source     " << s.path << " [" << s.format << "] sha256 " << s.sha256 << "\n";
  }
  for (const auto& t : m.tiles) {
    std::cout << "  tile       " << t.id << "  " << std::fixed << std::setprecision(1) << "["
              << t.bounds.min().x() << ", " << t.bounds.min().y() << "] .. [" << t.bounds.max().x()
              << ", " << t.bounds.max().y() << "]  " << std::defaultfloat << t.buildings
              << " buildings, " << t.neighbour_meshes << " neighbour meshes  " << t.file << "\n";
  }
}

const RegisterCommand kInfo([](CLI::App& app) {
  auto* cmd =
      app.add_subcommand("info", "Describe a city bundle, a city of tiles or a shadow atlas");
  auto path = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  cmd->add_option("path", *path, "City bundle directory or atlas file")->required();
  cmd->add_flag("--json", *json, "Print one JSON object");
  return [path, json]() {
    if (std::filesystem::is_regular_file(*path)) {
      // A shadow atlas: describe_atlas verifies the checksum before describing it.
      const auto a = shadow::describe_atlas(*path);
      if (*json) {
        std::cout << a.dump(2) << "\n";
      } else {
        print_atlas(a);
      }
      return 0;
    }
    if (mapping::is_city(*path)) {
      const auto c = mapping::load_city_manifest(*path);
      if (*json) {
        std::cout << mapping::city_manifest_to_json(c).dump(2) << "\n";
      } else {
        print_city(c);
      }
      return 0;
    }
    const auto m = mapping::load_bundle_metadata(*path);
    if (*json) {
      std::cout << mapping::metadata_to_json(m).dump(2) << "\n";
    } else {
      print_bundle(m);
    }
    return 0;
  };
});

}  // namespace
}  // namespace helio::cli
