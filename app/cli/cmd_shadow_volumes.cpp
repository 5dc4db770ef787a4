// `helio shadow-volumes BUNDLE --time T --out FILE`: exact sun-shadow volume of every building
// (or of the listed ones) at one instant, one closed mesh per building with its attributes.
#include "command_registry.hpp"

#include "helio/app/gis.hpp"
#include "helio/mapping/bundle.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/mapping/mesh_export.hpp"
#include "helio/mapping/units.hpp"
#include "helio/shadow/shadow_volume.hpp"
#include "helio/shadow/sun.hpp"
#include "helio/shadow/time.hpp"

#include <chrono>
#include <cmath>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

namespace helio::cli {
namespace {

struct ShadowVolumesOptions {
  std::string bundle;
  std::string time;
  std::string out;
  double max_length_m = std::numeric_limits<double>::infinity();
  std::string buildings;  // comma-separated ids; empty: all
  double building_time_limit_s = 30;
  bool quiet = false;
};

std::vector<std::uint32_t> select_buildings(const mapping::CityBundle& bundle,
                                            const std::string& list) {
  std::vector<std::uint32_t> out;
  if (list.empty()) {
    for (std::uint32_t i = 0; i < bundle.buildings.size(); ++i) out.push_back(i);
    return out;
  }
  std::map<std::string, std::uint32_t> by_id;
  for (std::uint32_t i = 0; i < bundle.buildings.size(); ++i)
    by_id.emplace(bundle.buildings[i].id, i);
  std::stringstream ss(list);
  std::string id;
  while (std::getline(ss, id, ',')) {
    if (id.empty()) continue;
    auto it = by_id.find(id);
    if (it == by_id.end())
      throw RangeError("--buildings: no building with id '" + id + "' in " +
                       bundle.metadata.bundle_id);
    out.push_back(it->second);
  }
  if (out.empty()) throw RangeError("--buildings: no building id given");
  return out;
}

/// Drops the buildings without triangles (e.g. a building part merged elsewhere).
void drop_buildings_without_triangles(const mapping::CityBundle& bundle,
                                      std::vector<std::uint32_t>& selected) {
  std::vector<bool> has_triangles(bundle.buildings.size(), false);
  for (auto b : bundle.mesh.triangle_building)
    if (b < has_triangles.size()) has_triangles[b] = true;
  std::erase_if(selected, [&](std::uint32_t b) { return !has_triangles[b]; });
}

/// One usable volume as a named mesh with its attributes.
mapping::ExportMesh export_mesh(const shadow::ShadowVolume& v, shadow::UtcTime t) {
  mapping::ExportMesh m;
  m.name = v.building_id;
  m.vertices = v.vertices;
  m.triangles = v.triangles;
  m.attributes = {{"building_id", v.building_id},
                  {"building_index", static_cast<std::int64_t>(v.building)},
                  {"time_utc", shadow::format_iso8601(t)},
                  {"sun_azimuth_deg", rad_to_deg(v.sun_azimuth_rad)},
                  {"sun_elevation_deg", rad_to_deg(v.sun_elevation_rad)},
                  {"volume_m3", v.volume_m3},
                  {"sweep_length_m", v.sweep_length_m},
                  {"ground_z_m", v.ground_z_m},
                  {"building_repaired", v.building_repaired},
                  {"touches_itself", v.touches_itself},
                  {"includes_building", v.includes_building}};
  return m;
}

/// What became of the buildings: exported meshes, counts, and the ids that failed.
struct Outcome {
  std::vector<mapping::ExportMesh> meshes;
  std::size_t empty = 0, cancelled = 0;
  std::vector<std::string> failed;
};

/// Sorts the volumes into exported meshes, empty, cancelled and failed (reported on stderr).
Outcome sort_volumes(const std::vector<shadow::ShadowVolume>& volumes, shadow::UtcTime t) {
  using shadow::ShadowVolumeStatus;
  Outcome out;
  for (const auto& v : volumes) {
    if (v.status == ShadowVolumeStatus::kEmpty) {
      ++out.empty;
    } else if (v.status == ShadowVolumeStatus::kCancelled) {
      // Never set by this command (no should_stop); counted apart so that it is not a failure.
      ++out.cancelled;
    } else if (!v.usable()) {
      out.failed.push_back(v.building_id.empty() ? std::to_string(v.building) : v.building_id);
      std::cerr << "shadow-volumes: building " << out.failed.back() << ": "
                << (v.problem.empty() ? "rounded mesh failed the validity checks" : v.problem)
                << "\n";
    } else {
      out.meshes.push_back(export_mesh(v, t));
    }
  }
  return out;
}

/// The volumes of the selected buildings, with a progress line every 10 buildings.
std::vector<shadow::ShadowVolume> compute_volumes(const ShadowVolumesOptions& o,
                                                  const mapping::CityBundle& bundle,
                                                  const shadow::SunPosition& sun, shadow::UtcTime t,
                                                  const std::vector<std::uint32_t>& selected) {
  constexpr std::size_t kProgressEvery = 10;
  std::vector<std::string> ids;
  for (const auto& b : bundle.buildings) ids.push_back(b.id);
  shadow::ShadowVolumeOptions options;
  options.max_length_m = o.max_length_m;
  options.building_time_limit_s = o.building_time_limit_s;
  const auto start = std::chrono::steady_clock::now();
  auto progress = [&](std::size_t done, std::size_t total) {
    if (o.quiet || (done % kProgressEvery != 0 && done != total)) return;
    const double s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::cerr << "shadow-volumes: " << done << "/" << total << " buildings, " << s << " s\n";
  };
  return shadow::compute_shadow_volumes(bundle.mesh, sun, t, options, selected, ids, progress);
}

int run(const ShadowVolumesOptions& o) {
  using namespace helio::shadow;
  if (!(o.max_length_m > 0)) throw RangeError("--max-length must be > 0 metres");
  if (!(o.building_time_limit_s > 0)) throw RangeError("--building-time-limit must be > 0 seconds");
  const UtcTime t = parse_iso8601(o.time);
  const mapping::CityBundle bundle = mapping::load_bundle(o.bundle);
  const auto& origin = bundle.metadata.origin;
  const SunPosition sun = sun_position(origin.lat_deg, origin.lon_deg, origin.h_m, t);
  const double elevation_deg = rad_to_deg(std::asin(std::clamp(sun.direction_enu.z(), -1.0, 1.0)));
  std::vector<std::uint32_t> selected = select_buildings(bundle, o.buildings);
  // glTF outputs say where the bundle's ENU frame is (docs/gis.md).
  const mapping::GltfGeoreference geo = app::gltf_georeference(bundle.metadata.crs, origin);

  if (!sun.above_horizon()) {
    // Everything is shaded: not an error, and no volume to build. An empty scene is written
    // so that a pipeline finds the file it asked for (docs/shadow_volumes.md).
    std::cout << "sun below the horizon at " << format_iso8601(t) << " (elevation " << elevation_deg
              << " deg): every point is shaded; wrote an empty scene to " << o.out << "\n";
    mapping::export_meshes({}, o.out, &geo);
    return 0;
  }
  drop_buildings_without_triangles(bundle, selected);
  const Outcome r = sort_volumes(compute_volumes(o, bundle, sun, t, selected), t);
  mapping::export_meshes(r.meshes, o.out, &geo);
  std::cout << "wrote " << o.out << ": " << r.meshes.size() << " shadow volumes at "
            << format_iso8601(t) << " (sun azimuth " << rad_to_deg(sun.azimuth_rad)
            << " deg, elevation " << elevation_deg << " deg); " << r.empty << " empty, ";
  if (r.cancelled > 0) std::cout << r.cancelled << " cancelled, ";
  std::cout << r.failed.size() << " failed";
  for (std::size_t i = 0; i < r.failed.size(); ++i) std::cout << (i ? "," : ": ") << r.failed[i];
  std::cout << "\n";
  return 0;
}

const RegisterCommand kRegister([](CLI::App& app) -> std::function<int()> {
  auto o = std::make_shared<ShadowVolumesOptions>();
  auto* cmd = app.add_subcommand(
      "shadow-volumes",
      "Exact sun-shadow volume of each building at one instant (closed meshes, CGAL)");
  cmd->add_option("bundle", o->bundle, "City bundle directory (from helio import)")->required();
  cmd->add_option("--time", o->time, "UTC instant, ISO 8601 with an offset, e.g. 2024-06-21T12:00Z")
      ->required();
  cmd->add_option("--out", o->out,
                  "Output scene, format from the extension: .glb, .gltf, .ply, .obj")
      ->required();
  cmd->add_option("--max-length", o->max_length_m,
                  "Maximum shadow length along the sun ray, metres (default: down to the ground)");
  cmd->add_option("--buildings", o->buildings,
                  "Comma-separated building ids to process (default: all)");
  cmd->add_option("--building-time-limit", o->building_time_limit_s,
                  "Give up on a building after this many seconds of CPU time and go on (default "
                  "30; inf: none)");
  cmd->add_flag("--quiet", o->quiet, "No progress lines on stderr");
  return [o]() { return run(*o); };
});

}  // namespace
}  // namespace helio::cli
