// Quick maps of `helio plan --map FILE`: a bundle directory, an OctoMap .bt file or a MovingAI
// 3D voxel file, and the VoxelGridEnvironment over the latter.
#pragma once

#include "helio/mapping/city_model.hpp"
#include "helio/shadow/environment.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace helio::app {

/// MovingAI 3D voxel map (Brewer & Sturtevant 2018, "Benchmarks for pathfinding in 3D voxel
/// space"): cells of 1 m, cell (x, y, z) the cube [x, x+1) x [y, y+1) x [z, z+1). No sun
/// model: the sun is fixed at the zenith and nothing casts shadows (sunlit everywhere).
///
/// Memory: one bit per cell (occupancy packed in 64-bit words), nothing per occupied cell.
class VoxelGridEnvironment final : public shadow::Environment {
 public:
  /// occupied: nx * ny * nz bytes, x fastest, non-zero = occupied.
  VoxelGridEnvironment(int nx, int ny, int nz, const std::vector<std::uint8_t>& occupied);
  /// Packed form: bit (c % 64) of words[c / 64] for cell c = (z * ny + y) * nx + x.
  struct Packed {
    std::vector<std::uint64_t> words;
  };
  VoxelGridEnvironment(int nx, int ny, int nz, Packed occupied);

  int nx() const { return nx_; }
  int ny() const { return ny_; }
  int nz() const { return nz_; }
  bool cell_occupied(int x, int y, int z) const {
    const std::size_t c =
        (std::size_t(z) * std::size_t(ny_) + std::size_t(y)) * std::size_t(nx_) + std::size_t(x);
    return (bits_[c >> 6] >> (c & 63)) & 1u;
  }
  /// Number of occupied cells.
  std::size_t occupied_cells() const { return occupied_count_; }
  /// Bytes held: the object and the bit array.
  std::size_t memory_bytes() const {
    return sizeof(*this) + bits_.capacity() * sizeof(std::uint64_t);
  }

  Eigen::AlignedBox3d bounds() const override;
  /// The cell's state inside the grid; outside it unknown (the file says nothing there).
  shadow::Occupancy occupancy(const Eigen::Vector3d& p) const override;
  /// Distance to the nearest occupied cell centre or the map's faces, metres. Exact, by
  /// Chebyshev rings of cells around p's cell until no closer centre can remain: O(d^3) cells
  /// for an answer d (cells), so cheap near obstacles and slow in wide open space.
  double clearance(const Eigen::Vector3d& p) const override;
  bool sunlit(const Eigen::Vector3d& p, shadow::UtcTime t) const override;
  double solar_power(const shadow::Pose& pose, shadow::UtcTime t) const override;
  shadow::SunPosition sun(shadow::UtcTime t) const override;

 private:
  int nx_, ny_, nz_;
  std::vector<std::uint64_t> bits_;
  std::size_t occupied_count_ = 0;
};

/// Reads a MovingAI voxel file: first line "voxel X Y Z", then one "x y z" per occupied cell.
/// Throws InputError naming file and line for malformed lines or cells outside the map.
std::shared_ptr<VoxelGridEnvironment> read_movingai_voxels(const std::filesystem::path& file);

/// A quick map and how to lay a lattice over it.
struct QuickMap {
  std::shared_ptr<const shadow::Environment> env;
  std::string kind;               ///< "bundle", "octomap" or "movingai".
  double resolution_m = 1;        ///< Native cell size, metres.
  bool cell_coordinates = false;  ///< MovingAI: --start/--goal are cell indices.
  std::optional<mapping::GeoPoint> origin;
};

/// Opens a bundle directory, an OctoMap .bt file or a MovingAI voxel file (by content: the
/// first word "voxel"). Bundles and .bt have the sun fixed at the zenith unless departure is
/// given (then the ephemeris at the bundle origin). Throws InputError naming the file.
QuickMap load_quick_map(const std::filesystem::path& file,
                        std::optional<shadow::UtcTime> departure = {});

}  // namespace helio::app
