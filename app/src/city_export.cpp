// A whole city as one mesh (app/include/helio/app/city_export.hpp).
#include "helio/app/city_export.hpp"

#include "helio/mapping/bundle.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/mapping/geodesy.hpp"

#include <limits>
#include <unordered_set>

namespace helio::app {
namespace fs = std::filesystem;

std::string central_tile(const mapping::CityManifest& city) {
  if (city.tiles.empty()) throw InputError("the city has no tiles");
  Eigen::AlignedBox2d extent;
  for (const auto& t : city.tiles) extent.extend(t.bounds);
  const Eigen::Vector2d centre = extent.center();
  const mapping::CityTile* best = nullptr;
  double best_d = std::numeric_limits<double>::infinity();
  for (const auto& t : city.tiles) {
    const double d = (t.bounds.center() - centre).squaredNorm();
    if (d < best_d) best_d = d, best = &t;
  }
  return best->id;
}

CityExport city_export_meshes(const fs::path& city_dir, const std::string& frame_tile) {
  const mapping::CityManifest city = mapping::load_city_manifest(city_dir);
  CityExport out;
  out.frame_tile = frame_tile.empty() ? central_tile(city) : frame_tile;
  const mapping::CityTile* target = nullptr;
  for (const auto& t : city.tiles)
    if (t.id == out.frame_tile) target = &t;
  if (!target) {
    throw InputError((city_dir / mapping::kCityManifestFile).string() + ": no tile '" +
                     out.frame_tile + "'");
  }
  out.origin = target->origin;
  const mapping::LocalFrame to_frame(target->origin);
  for (const auto& t : city.tiles) {
    const mapping::CityBundle bundle = mapping::load_bundle_geometry(city_dir / t.file);
    ++out.tiles;
    const std::unordered_set<std::string> copies(bundle.metadata.neighbour_buildings.begin(),
                                                 bundle.metadata.neighbour_buildings.end());
    // Tiles share one ellipsoid and differ by a rigid move, so the move keeps every distance.
    const Eigen::Isometry3d move = mapping::LocalFrame(t.origin).transform_to(to_frame);
    for (const auto& b : bundle.buildings) {
      if (copies.contains(b.id)) continue;
      mapping::ExportMesh m;
      m.name = b.id;
      m.vertices.reserve(b.vertices.size());
      for (const auto& v : b.vertices) m.vertices.push_back(move * v);
      m.triangles = b.triangles;
      m.attributes.emplace_back("tile", t.id);
      out.meshes.push_back(std::move(m));
    }
  }
  return out;
}

}  // namespace helio::app
