// Quick maps of `helio plan --map`: a bundle directory (opened by open_world, world.hpp), an
// OctoMap .bt file, or a MovingAI 3D voxel file.
#include "helio/app/quick_map.hpp"

#include "helio/app/world.hpp"
#include "helio/mapping/errors.hpp"

#include <octomap/OcTree.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <fstream>
#include <sstream>

namespace helio::app {
namespace fs = std::filesystem;

namespace {

std::size_t cells_of(int nx, int ny, int nz) {
  if (nx <= 0 || ny <= 0 || nz <= 0) throw RangeError("voxel grid: bad dimensions");
  return std::size_t(nx) * std::size_t(ny) * std::size_t(nz);
}

VoxelGridEnvironment::Packed pack(int nx, int ny, int nz, const std::vector<std::uint8_t>& occ) {
  const std::size_t n = cells_of(nx, ny, nz);
  if (occ.size() != n) throw RangeError("voxel grid: bad dimensions");
  VoxelGridEnvironment::Packed p;
  p.words.assign((n + 63) / 64, 0);
  for (std::size_t c = 0; c < n; ++c)
    if (occ[c]) p.words[c >> 6] |= std::uint64_t{1} << (c & 63);
  return p;
}

}  // namespace

VoxelGridEnvironment::VoxelGridEnvironment(int nx, int ny, int nz,
                                           const std::vector<std::uint8_t>& occ)
    : VoxelGridEnvironment(nx, ny, nz, pack(nx, ny, nz, occ)) {}

VoxelGridEnvironment::VoxelGridEnvironment(int nx, int ny, int nz, Packed occ)
    : nx_(nx), ny_(ny), nz_(nz), bits_(std::move(occ.words)) {
  const std::size_t n = cells_of(nx, ny, nz);
  if (bits_.size() != (n + 63) / 64) throw RangeError("voxel grid: bad dimensions");
  if (n % 64) bits_.back() &= (std::uint64_t{1} << (n % 64)) - 1;  // no bits past the end
  for (std::uint64_t w : bits_) occupied_count_ += std::size_t(std::popcount(w));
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
  const int cx = int(std::floor(p.x())), cy = int(std::floor(p.y())), cz = int(std::floor(p.z()));
  // p lies in cell (cx, cy, cz), so every cell centre on Chebyshev ring r around it is at least
  // r - 1/2 away: stop at the first ring that cannot beat d.
  for (int r = 0; r - 0.5 < d; ++r) {
    const int z0 = std::max(cz - r, 0), z1 = std::min(cz + r, nz_ - 1);
    const int y0 = std::max(cy - r, 0), y1 = std::min(cy + r, ny_ - 1);
    for (int z = z0; z <= z1; ++z)
      for (int y = y0; y <= y1; ++y) {
        const bool full_row = std::abs(z - cz) == r || std::abs(y - cy) == r;
        const int step = full_row ? 1 : 2 * r;  // inner rows: only x = cx - r and cx + r
        for (int x = cx - r; x <= cx + r; x += std::max(step, 1)) {
          if (x < 0 || x >= nx_ || !cell_occupied(x, y, z)) continue;
          d = std::min(d, (Eigen::Vector3d(x + 0.5, y + 0.5, z + 0.5) - p).norm());
        }
      }
  }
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
  VoxelGridEnvironment::Packed occ;  // one bit per cell from the start (no byte-per-cell copy)
  occ.words.assign((std::size_t(nx * ny * nz) + 63) / 64, 0);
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
    const auto c = std::size_t((z * ny + y) * nx + x);
    occ.words[c >> 6] |= std::uint64_t{1} << (c & 63);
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
