#include "helio/mapping/validation.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <map>
#include <unordered_map>

namespace helio::mapping {
namespace {

struct CellKey {
  std::int64_t x, y, z;
  bool operator==(const CellKey&) const = default;
};
struct CellKeyHash {
  std::size_t operator()(const CellKey& k) const {
    return std::hash<std::int64_t>()(k.x * 73856093 ^ k.y * 19349663 ^ k.z * 83492791);
  }
};

}  // namespace

bool clean_building(Building& b, double tol, ValidationReport& report) {
  // Weld: snap to a grid of size tol and merge vertices within tol of a neighbour cell's one.
  std::vector<std::uint32_t> remap(b.vertices.size());
  std::vector<Eigen::Vector3d> welded;
  welded.reserve(b.vertices.size());
  std::unordered_map<CellKey, std::vector<std::uint32_t>, CellKeyHash> grid;
  for (std::size_t i = 0; i < b.vertices.size(); ++i) {
    const Eigen::Vector3d& p = b.vertices[i];
    const CellKey c{static_cast<std::int64_t>(std::floor(p.x() / tol)),
                    static_cast<std::int64_t>(std::floor(p.y() / tol)),
                    static_cast<std::int64_t>(std::floor(p.z() / tol))};
    std::int64_t found = -1;
    for (std::int64_t dx = -1; dx <= 1 && found < 0; ++dx)
      for (std::int64_t dy = -1; dy <= 1 && found < 0; ++dy)
        for (std::int64_t dz = -1; dz <= 1 && found < 0; ++dz) {
          auto it = grid.find({c.x + dx, c.y + dy, c.z + dz});
          if (it == grid.end()) continue;
          for (std::uint32_t w : it->second) {
            if ((welded[w] - p).squaredNorm() <= tol * tol) {
              found = w;
              break;
            }
          }
        }
    if (found < 0) {
      found = static_cast<std::int64_t>(welded.size());
      welded.push_back(p);
      grid[c].push_back(static_cast<std::uint32_t>(found));
    }
    remap[i] = static_cast<std::uint32_t>(found);
  }

  std::vector<TriangleIndices> kept;
  kept.reserve(b.triangles.size());
  std::map<std::array<std::uint32_t, 3>, int> seen;
  for (const auto& t0 : b.triangles) {
    if (t0[0] >= remap.size() || t0[1] >= remap.size() || t0[2] >= remap.size()) {
      ++report.degenerate_triangles_dropped;
      continue;
    }
    TriangleIndices t{remap[t0[0]], remap[t0[1]], remap[t0[2]]};
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) {
      ++report.degenerate_triangles_dropped;
      continue;
    }
    const Eigen::Vector3d n = (welded[t[1]] - welded[t[0]]).cross(welded[t[2]] - welded[t[0]]);
    // Zero area relative to the longest edge: collinear vertices (GLU leaves many of these).
    const double e =
        std::max({(welded[t[1]] - welded[t[0]]).norm(), (welded[t[2]] - welded[t[1]]).norm(),
                  (welded[t[0]] - welded[t[2]]).norm()});
    if (!(n.norm() > 1e-9 * e * e) || !(n.norm() > tol * tol)) {
      ++report.degenerate_triangles_dropped;
      continue;
    }
    std::array<std::uint32_t, 3> key = t;
    std::sort(key.begin(), key.end());
    if (seen[key]++ > 0) {
      ++report.duplicate_triangles_dropped;
      continue;
    }
    kept.push_back(t);
  }

  // Drop unused vertices so the mesh stays compact.
  std::vector<std::int64_t> used(welded.size(), -1);
  std::vector<Eigen::Vector3d> compact;
  for (auto& t : kept) {
    for (auto& v : t) {
      if (used[v] < 0) {
        used[v] = static_cast<std::int64_t>(compact.size());
        compact.push_back(welded[v]);
      }
      v = static_cast<std::uint32_t>(used[v]);
    }
  }
  b.vertices = std::move(compact);
  b.triangles = std::move(kept);
  return !b.triangles.empty();
}

bool is_closed(const Building& b) {
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> edges;
  for (const auto& t : b.triangles) {
    for (int i = 0; i < 3; ++i) {
      std::uint32_t a = t[static_cast<std::size_t>(i)],
                    c = t[static_cast<std::size_t>((i + 1) % 3)];
      if (a > c) std::swap(a, c);
      ++edges[{a, c}];
    }
  }
  if (edges.empty()) return false;
  return std::all_of(edges.begin(), edges.end(), [](const auto& e) { return e.second == 2; });
}

void clean_model(std::vector<Building>& buildings, double tol, ValidationReport& report,
                 std::vector<std::string>& removed) {
  std::vector<Building> kept;
  kept.reserve(buildings.size());
  for (auto& b : buildings) {
    if (!clean_building(b, tol, report)) {
      removed.push_back(b.id);
      continue;
    }
    if (!is_closed(b)) report.open_buildings.push_back(b.id);
    kept.push_back(std::move(b));
  }
  buildings = std::move(kept);
}

}  // namespace helio::mapping
