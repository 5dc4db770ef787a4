// Scenes for the HTTP bridge (http_bridge.hpp): buildings as export meshes and one GLB in
// memory, written by mapping's exporter (assimp) so that the viewer gets what `helio export`
// writes.
#include "helio/mapping/bundle.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/server/http_bridge.hpp"

#include <stdlib.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

namespace helio::server {

namespace fs = std::filesystem;

std::string meshes_to_glb(const std::vector<mapping::ExportMesh>& meshes) {
  // assimp writes files only: a private temporary directory, removed on every path out.
  std::string pattern = (fs::temp_directory_path() / "helio-glb-XXXXXX").string();
  if (!::mkdtemp(pattern.data()))
    throw InputError("cannot create a temporary directory under " +
                     fs::temp_directory_path().string() + " for a GLB");
  const fs::path dir(pattern);
  struct Cleanup {
    fs::path dir;
    ~Cleanup() {
      std::error_code ignored;
      fs::remove_all(dir, ignored);
    }
  } cleanup{dir};
  const fs::path file = dir / "scene.glb";
  mapping::export_meshes(meshes, file);
  std::ifstream in(file, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  if (!in) throw InputError(file.string() + ": cannot read the GLB just written");
  return std::move(ss).str();
}

std::vector<mapping::ExportMesh> building_meshes(
    const mapping::CityBundle& bundle,
    const std::function<Eigen::Vector3d(const Eigen::Vector3d&)>& move) {
  std::vector<mapping::ExportMesh> out;
  out.reserve(bundle.buildings.size());
  for (const auto& b : bundle.buildings) {
    if (b.triangles.empty()) continue;
    mapping::ExportMesh m;
    m.name = b.id;
    double zmin = std::numeric_limits<double>::infinity(), zmax = -zmin;
    m.vertices.reserve(b.vertices.size());
    for (const auto& v : b.vertices) {
      zmin = std::min(zmin, v.z());
      zmax = std::max(zmax, v.z());
      m.vertices.push_back(move ? move(v) : v);
    }
    m.triangles = b.triangles;
    const bool attribute = std::isfinite(b.height_m);
    m.attributes.emplace_back("building_id", b.id);
    m.attributes.emplace_back("height_m", attribute ? b.height_m : zmax - zmin);
    m.attributes.emplace_back("height_source", std::string(attribute ? "attribute" : "geometry"));
    if (!b.parent_id.empty()) m.attributes.emplace_back("parent_id", b.parent_id);
    out.push_back(std::move(m));
  }
  return out;
}

}  // namespace helio::server
