// Occupancy of the city's air volume: an OctoMap OcTree in local ENU metres, buildings solid.
#pragma once

#include "helio/mapping/city_model.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <memory>

namespace octomap {
class OcTree;
}

namespace helio::mapping {

/// State of a point in the occupancy map.
enum class CellState { kFree, kOccupied, kUnknown };

/// Read-only view of an OcTree with the bundle's mapped box. Thread-safe for queries.
class OccupancyMap {
 public:
  explicit OccupancyMap(std::shared_ptr<const octomap::OcTree> tree);

  /// Free / occupied inside the mapped volume; kUnknown outside it.
  CellState state(const Eigen::Vector3d& p) const;
  /// True when p is inside a building, below the ground, or outside the mapped volume.
  bool blocked(const Eigen::Vector3d& p) const { return state(p) != CellState::kFree; }
  double resolution() const;
  /// The mapped volume (local metres): cell-aligned box the tree knows.
  Eigen::AlignedBox3d bounds() const;
  const octomap::OcTree& tree() const { return *tree_; }
  std::shared_ptr<const octomap::OcTree> shared_tree() const { return tree_; }

 private:
  std::shared_ptr<const octomap::OcTree> tree_;
  Eigen::AlignedBox3d bounds_;
};

/// Options of the voxeliser.
struct VoxelizeOptions {
  double resolution_m = 1.0;  ///< Voxel edge length, metres (0.05 to 10).
  double air_above_m = 50.0;  ///< Free air mapped above the highest roof, metres.
  double margin_m = 20.0;     ///< Free air mapped around the buildings' footprint, metres.
  double ground_z_m = 0.0;    ///< Flat ground height (local z); below it is occupied.
  /// Optional terrain surface (local ENU): where it covers a column, the column is occupied
  /// up to the terrain's highest surface over the column centre instead of ground_z_m.
  std::vector<Building> terrain;
  /// Optional horizontal box (local metres) the mapped volume covers as well as the
  /// buildings' box (a city's tile covers its whole square); empty by default.
  Eigen::AlignedBox2d cover_xy;
};

/// Solid voxelisation: a cell is occupied when its centre is inside a building (column
/// parity per building; an open building's column is closed down to the building's base),
/// below a building down to the ground (buildings stand on the ground), or where a building
/// surface crosses the open cell. Cells between ground and top inside the mapped box are free
/// otherwise; below ground_z is occupied. The mapped box is the buildings' box plus margins,
/// rounded outwards to 32-cell blocks (so that its faces do not cut OcTree blocks). Builds the
/// tree bottom-up with pruned inner nodes, without per-voxel updateNode.
std::shared_ptr<octomap::OcTree> voxelize(const std::vector<Building>& buildings,
                                          const VoxelizeOptions& options);

/// OctoMap's own insertion path, kept as the benchmark baseline: the same occupied cells,
/// inserted one updateNode call per voxel.
std::shared_ptr<octomap::OcTree> voxelize_with_update_node(const std::vector<Building>& buildings,
                                                           const VoxelizeOptions& options);

}  // namespace helio::mapping
