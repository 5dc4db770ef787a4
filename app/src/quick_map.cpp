// Quick maps of `helio plan --map`: a bundle directory (opened by open_world, world.hpp), an
// OctoMap .bt file, or a MovingAI 3D voxel file.
#include "helio/app/quick_map.hpp"

#include "helio/app/world.hpp"
#include "helio/mapping/errors.hpp"

#include <octomap/OcTree.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

namespace helio::app {
namespace fs = std::filesystem;

VoxelGridEnvironment::VoxelGridEnvironment(int nx, int ny, int nz, std::vector<std::uint8_t> occ)
    : nx_(nx), ny_(ny), nz_(nz), occ_(std::move(occ)) {
  if (nx <= 0 || ny <= 0 || nz <= 0 || occ_.size() != std::size_t(nx) * ny * nz)
    throw RangeError("voxel grid: bad dimensions");
  for (int z = 0; z < nz; ++z)
    for (int y = 0; y < ny; ++y)
      for (int x = 0; x < nx; ++x)
        if (cell_occupied(x, y, z)) occupied_list_.emplace_back(x + 0.5, y + 0.5, z + 0.5);
}

bool VoxelGridEnvironment::cell_occupied(int x, int y, int z) const {
  return occ_[(std::size_t(z) * ny_ + y) * nx_ + x] != 0;
}

Eigen::AlignedBox3d VoxelGridEnvironment::bounds() const {
  return {Eigen::Vector3d::Zero(), Eigen::Vector3d(nx_, ny_, nz_)};
}

shadow::Occupancy VoxelGridEnvironment::occupancy(const Eigen::Vector3d& p) const {
  if (!(p.x() >= 0 && p.y() >= 0 && p.z() >= 0 && p.x() < nx_ && p.y() < ny_ && p.z() < nz_))
    return shadow::Occupancy::unknown;  // also NaN
  const int x = int(std::floor(p.x())), y = int(std::floor(p.y())), z = int(std::floor(p.z()));
  return cell_occupied(x, y, z) ? shadow::Occupancy::occupied : shadow::Occupancy::free;
}

double VoxelGridEnvironment::clearance(const Eigen::Vector3d& p) const {
  if (occupied(p)) return 0.0;
  double d = std::min({p.x(), nx_ - p.x(), p.y(), ny_ - p.y(), p.z(), nz_ - p.z()});
  for (const auto& c : occupied_list_) d = std::min(d, (c - p).norm());
  return d;
}

bool VoxelGridEnvironment::sunlit(const Eigen::Vector3d& p, shadow::UtcTime) const {
  return !occupied(p);
}

double VoxelGridEnvironment::solar_power(const shadow::Pose&, shadow::UtcTime) const { return 0.0; }

shadow::SunPosition VoxelGridEnvironment::sun(shadow::UtcTime) const { return {}; }

std::shared_ptr<VoxelGridEnvironment> read_movingai_voxels(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw InputError(file.string() + ": cannot open file");
  const std::string f = file.string();
  std::string line;
  std::size_t line_no = 0;
  long long nx = 0, ny = 0, nz = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream ls(line);
    std::string word;
    ls >> word >> nx >> ny >> nz;
    if (word != "voxel" || !ls)
      throw InputError(f + ":" + std::to_string(line_no) + ": expected 'voxel X Y Z'");
    break;
  }
  if (nx <= 0 || ny <= 0 || nz <= 0 || nx * ny * nz > 2'000'000'000LL)
    throw InputError(f + ": missing or invalid 'voxel X Y Z' header");
  std::vector<std::uint8_t> occ(std::size_t(nx * ny * nz), 0);
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream ls(line);
    long long x, y, z;
    std::string extra;
    if (!(ls >> x >> y >> z) || (ls >> extra))
      throw InputError(f + ":" + std::to_string(line_no) + ": expected 'x y z' cell indices");
    if (x < 0 || y < 0 || z < 0 || x >= nx || y >= ny || z >= nz)
      throw InputError(f + ":" + std::to_string(line_no) + ": cell outside the map");
    occ[std::size_t((z * ny + y) * nx + x)] = 1;
  }
  return std::make_shared<VoxelGridEnvironment>(int(nx), int(ny), int(nz), std::move(occ));
}

QuickMap load_quick_map(const fs::path& file, std::optional<shadow::UtcTime> departure) {
  QuickMap q;
  if (!fs::exists(file)) throw InputError(file.string() + ": no such file or directory");
  WorldUse use;
  if (departure)
    use.departure = departure;
  else
    use.fixed_sun_enu = Eigen::Vector3d(0, 0, 1);
  if (fs::is_directory(file)) {
    WorldSource source;
    source.bundle = file;
    const World w = open_world(source, use);
    q.kind = "bundle";
    q.resolution_m = w.bundle->metadata.resolution_m;
    q.origin = w.bundle->metadata.origin;
    q.env = w.env;
    return q;
  }
  std::ifstream in(file, std::ios::binary);
  std::string first;
  in >> first;
  if (first == "voxel") {
    q.kind = "movingai";
    q.resolution_m = 1;
    q.cell_coordinates = true;
    q.env = read_movingai_voxels(file);
    return q;
  }
  if (file.extension() != ".bt")
    throw InputError(file.string() +
                     ": not a bundle directory, an OctoMap .bt file or a "
                     "MovingAI voxel file (first line 'voxel X Y Z')");
  auto tree = std::make_shared<octomap::OcTree>(0.1);
  std::ifstream bt(file, std::ios::binary);
  if (!bt || !tree->readBinary(bt))
    throw InputError(file.string() + ": cannot read OctoMap binary tree");
  auto b = std::make_shared<mapping::CityBundle>();
  b->occupancy = std::make_shared<mapping::OccupancyMap>(tree);
  b->metadata.resolution_m = tree->getResolution();
  b->metadata.bbox = b->occupancy->bounds();
  q.kind = "octomap";
  q.resolution_m = tree->getResolution();
  // No mesh: nothing casts shadows. The same policy as a bundle without an atlas.
  const auto o =
      environment_options(b->occupancy->bounds(), nullptr, use, shadow::ShadowMode::atlas);
  q.env = std::make_shared<shadow::LocalEnvironment>(b, o);
  return q;
}

}  // namespace helio::app
