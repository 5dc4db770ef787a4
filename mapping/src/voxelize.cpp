// Solid voxelisation of building meshes into an OctoMap OcTree.
//
// 1. A dense bit grid over the mapped box (key-aligned with the OcTree) is filled:
//    interiors by column parity per building (a vertical line through a cell-column centre
//    crosses a closed surface an even number of times; an open building's odd count is closed
//    at the building's base), the space under a building down to the ground, surfaces by
//    clipping each triangle against each column's square, and the ground below ground_z.
// 2. A pyramid of block states (free / occupied / mixed / unknown) is built over the grid and
//    the tree is created top-down, uniform blocks becoming pruned leaves directly. This avoids
//    one updateNode descent per voxel (kept as voxelize_with_update_node for the benchmark).
#include "helio/mapping/occupancy.hpp"

#include "helio/mapping/errors.hpp"

#include <octomap/OcTree.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>

namespace helio::mapping {
namespace {

constexpr int kPyramidLevels = 5;  // blocks of up to 32^3 cells come from the pyramid
constexpr int kTreeDepth = 16;     // OctoMap's fixed depth
constexpr std::int64_t kKeyOffset = 32768;

enum BlockState : std::uint8_t { kUnknownBlock = 0, kFreeBlock = 1, kOccBlock = 2, kMixed = 3 };

/// The dense grid: cells [k0, k0 + n) in key space per axis, z fastest.
struct DenseGrid {
  std::array<std::int64_t, 3> k0{};  // first key per axis (aligned to 2^kPyramidLevels)
  std::array<std::int64_t, 3> n{};   // cells per axis (multiple of 2^kPyramidLevels)
  std::array<std::int64_t, 3> lo{};  // mapped box, keys inclusive
  std::array<std::int64_t, 3> hi{};
  double res = 1;
  std::vector<std::uint64_t> bits;  // occupied bits

  std::size_t index(std::int64_t ix, std::int64_t iy, std::int64_t iz) const {
    return static_cast<std::size_t>((iy * n[0] + ix) * n[2] + iz);
  }
  void set(std::size_t i) { bits[i >> 6] |= (std::uint64_t{1} << (i & 63)); }
  bool get(std::size_t i) const { return (bits[i >> 6] >> (i & 63)) & 1u; }
  /// Sets cells iz in [a, b] of one column (grid-relative indices, clamped).
  void set_column_range(std::int64_t ix, std::int64_t iy, std::int64_t a, std::int64_t b) {
    a = std::max<std::int64_t>(a, lo[2] - k0[2]);
    b = std::min<std::int64_t>(b, hi[2] - k0[2]);
    if (a > b) return;
    // z is the fastest index, so a column range is a run of bits: set it word by word.
    std::size_t first = index(ix, iy, a), last = index(ix, iy, b);
    while (first <= last) {
      const std::size_t word = first >> 6, bit = first & 63;
      const std::size_t count = std::min<std::size_t>(64 - bit, last - first + 1);
      const std::uint64_t mask =
          count == 64 ? ~std::uint64_t{0} : (((std::uint64_t{1} << count) - 1) << bit);
      bits[word] |= mask;
      first += count;
    }
  }
  double centre(int axis, std::int64_t i) const {
    return (static_cast<double>(k0[static_cast<std::size_t>(axis)] + i - kKeyOffset) + 0.5) * res;
  }
};

std::int64_t key_of(double coord, double res) {
  return static_cast<std::int64_t>(std::floor(coord / res)) + kKeyOffset;
}

DenseGrid make_grid(const std::vector<Building>& buildings, const VoxelizeOptions& o) {
  if (!(o.resolution_m >= 0.05 && o.resolution_m <= 10)) {
    std::ostringstream os;
    os << "resolution " << o.resolution_m << " m is outside [0.05, 10] m";
    throw RangeError(os.str());
  }
  Eigen::Vector3d bmin = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d bmax = -bmin;
  for (const auto& b : buildings)
    for (const auto& v : b.vertices) {
      bmin = bmin.cwiseMin(v);
      bmax = bmax.cwiseMax(v);
    }
  if (!bmin.allFinite()) throw InputError("no building vertices to voxelise");
  double ground_lo = o.ground_z_m, ground_hi = o.ground_z_m;
  for (const auto& t : o.terrain)
    for (const auto& v : t.vertices) {
      ground_lo = std::min(ground_lo, v.z());
      ground_hi = std::max(ground_hi, v.z());
    }
  const double r = o.resolution_m;
  DenseGrid g;
  g.res = r;
  const double half_extent = 32768.0 * r;  // OcTree key range
  for (int a = 0; a < 2; ++a) {
    const double lo = bmin[a] - o.margin_m, hi = bmax[a] + o.margin_m;
    if (lo <= -half_extent || hi >= half_extent) {
      std::ostringstream os;
      os << "the city spans " << (bmax[a] - bmin[a]) << " m along " << (a == 0 ? "x" : "y")
         << ", more than an OcTree at " << r << " m holds (" << 2 * half_extent << " m)";
      throw RangeError(os.str());
    }
    g.lo[static_cast<std::size_t>(a)] = key_of(lo, r);
    g.hi[static_cast<std::size_t>(a)] = key_of(hi, r);
  }
  // Ground at least one block (2^kPyramidLevels cells) thick below ground_z, air up to the
  // highest roof plus air_above_m.
  g.lo[2] = key_of(ground_lo, r) - (std::int64_t{1} << kPyramidLevels);
  g.hi[2] = key_of(std::max(bmax.z(), ground_hi) + o.air_above_m, r);
  if (g.hi[2] - kKeyOffset >= 32767) throw RangeError("city too tall for the OcTree");
  const std::int64_t align = std::int64_t{1} << kPyramidLevels;
  for (std::size_t a = 0; a < 3; ++a) {
    g.k0[a] = (g.lo[a] / align) * align;
    const std::int64_t end = ((g.hi[a] + align) / align) * align;  // exclusive, aligned
    g.n[a] = end - g.k0[a];
    // The mapped box is the aligned grid itself: its faces then fall on block boundaries,
    // so the blocks along them are uniform and the OcTree stays small (a box face or the
    // ground plane cut by a block would need a leaf per cell of the plane).
    g.lo[a] = g.k0[a];
    g.hi[a] = g.k0[a] + g.n[a] - 1;
  }
  const std::size_t cells = static_cast<std::size_t>(g.n[0] * g.n[1] * g.n[2]);
  if (cells > (std::size_t{1} << 36))
    throw RangeError("voxel grid too large; use a coarser resolution");
  g.bits.assign((cells + 63) / 64, 0);
  return g;
}

/// Edge function of (a -> b) at p, with a tie rule so that a point on an edge shared by two
/// triangles is counted by exactly one of them (rasterisers' top-left rule).
bool inside_edge(double ax, double ay, double bx, double by, double px, double py) {
  const double w = (bx - ax) * (py - ay) - (by - ay) * (px - ax);
  if (w != 0) return w > 0;
  const double dx = bx - ax, dy = by - ay;
  return dy < 0 || (dy == 0 && dx > 0);
}

/// Calls f(ix, iy, z) for every column whose centre lies in the triangle's xy projection
/// (edges shared by two triangles count once), z being the triangle's height there.
/// Vertical triangles cover no column.
template <class F>
void for_each_column_under(Eigen::Vector3d p0, Eigen::Vector3d p1, Eigen::Vector3d p2,
                           const DenseGrid& g, F&& f) {
  double area2 = (p1.x() - p0.x()) * (p2.y() - p0.y()) - (p1.y() - p0.y()) * (p2.x() - p0.x());
  if (area2 == 0) return;
  if (area2 < 0) {
    std::swap(p1, p2);
    area2 = -area2;
  }
  const double r = g.res;
  const Eigen::Vector3d mn = p0.cwiseMin(p1).cwiseMin(p2), mx = p0.cwiseMax(p1).cwiseMax(p2);
  const std::int64_t ix0 = std::max<std::int64_t>(0, key_of(mn.x(), r) - g.k0[0]);
  const std::int64_t ix1 = std::min<std::int64_t>(g.n[0] - 1, key_of(mx.x(), r) - g.k0[0]);
  const std::int64_t iy0 = std::max<std::int64_t>(0, key_of(mn.y(), r) - g.k0[1]);
  const std::int64_t iy1 = std::min<std::int64_t>(g.n[1] - 1, key_of(mx.y(), r) - g.k0[1]);
  for (std::int64_t iy = iy0; iy <= iy1; ++iy) {
    const double py = g.centre(1, iy);
    for (std::int64_t ix = ix0; ix <= ix1; ++ix) {
      const double px = g.centre(0, ix);
      if (!inside_edge(p0.x(), p0.y(), p1.x(), p1.y(), px, py) ||
          !inside_edge(p1.x(), p1.y(), p2.x(), p2.y(), px, py) ||
          !inside_edge(p2.x(), p2.y(), p0.x(), p0.y(), px, py))
        continue;
      // Barycentric height of the triangle above the column centre.
      const double w1 =
          ((px - p0.x()) * (p2.y() - p0.y()) - (py - p0.y()) * (p2.x() - p0.x())) / area2;
      const double w2 =
          ((p1.x() - p0.x()) * (py - p0.y()) - (p1.y() - p0.y()) * (px - p0.x())) / area2;
      f(ix, iy, p0.z() + w1 * (p1.z() - p0.z()) + w2 * (p2.z() - p0.z()));
    }
  }
}

void fill_interiors(const std::vector<Building>& buildings, DenseGrid& g) {
  const double r = g.res;
  std::vector<std::pair<std::int64_t, double>> hits;  // (column, z)
  for (const auto& b : buildings) {
    hits.clear();
    double base = std::numeric_limits<double>::infinity();
    for (const auto& v : b.vertices) base = std::min(base, v.z());
    for (const auto& t : b.triangles) {
      for_each_column_under(b.vertices[t[0]], b.vertices[t[1]], b.vertices[t[2]], g,
                            [&](std::int64_t ix, std::int64_t iy, double z) {
                              hits.emplace_back(iy * g.n[0] + ix, z);
                            });
    }
    std::sort(hits.begin(), hits.end());
    for (std::size_t i = 0; i < hits.size();) {
      std::size_t j = i;
      while (j < hits.size() && hits[j].first == hits[i].first) ++j;
      std::vector<double> zs;
      zs.reserve(j - i + 1);
      if ((j - i) % 2 == 1) zs.push_back(base);  // open building: close it at its base
      for (std::size_t k = i; k < j; ++k) zs.push_back(hits[k].second);
      std::sort(zs.begin(), zs.end());
      const std::int64_t col = hits[i].first;
      const std::int64_t ix = col % g.n[0], iy = col / g.n[0];
      // Buildings stand on the ground: without a terrain model, the space under a
      // building's lowest surface (soil on a slope, or a base above the lowest one) is
      // filled down to the ground rather than left as a gap a planner could fly into.
      {
        const double za = (zs.front() / r) - 0.5;
        const std::int64_t a = static_cast<std::int64_t>(std::ceil(za)) + kKeyOffset - g.k0[2];
        g.set_column_range(ix, iy, 0, a - 1);
      }
      for (std::size_t k = 0; k + 1 < zs.size(); k += 2) {
        // Cells whose centre lies in [zs[k], zs[k+1]].
        const double za = (zs[k] / r) - 0.5, zb = (zs[k + 1] / r) - 0.5;
        const std::int64_t a = static_cast<std::int64_t>(std::ceil(za)) + kKeyOffset - g.k0[2];
        const std::int64_t c = static_cast<std::int64_t>(std::floor(zb)) + kKeyOffset - g.k0[2];
        g.set_column_range(ix, iy, a, c);
      }
      i = j;
    }
  }
}

/// Clips a polygon against the half-plane axis-coordinate >= bound (keep_greater) or <=.
void clip(std::vector<Eigen::Vector3d>& poly, int axis, double bound, bool keep_greater) {
  std::vector<Eigen::Vector3d> out;
  out.reserve(poly.size() + 2);
  auto inside = [&](const Eigen::Vector3d& p) {
    return keep_greater ? p[axis] >= bound : p[axis] <= bound;
  };
  for (std::size_t i = 0; i < poly.size(); ++i) {
    const Eigen::Vector3d& a = poly[i];
    const Eigen::Vector3d& b = poly[(i + 1) % poly.size()];
    const bool ia = inside(a), ib = inside(b);
    if (ia) out.push_back(a);
    if (ia != ib) {
      const double t = (bound - a[axis]) / (b[axis] - a[axis]);
      out.push_back(a + t * (b - a));
    }
  }
  poly.swap(out);
}

void fill_surfaces(const std::vector<Building>& buildings, DenseGrid& g) {
  const double r = g.res;
  std::vector<Eigen::Vector3d> poly;
  for (const auto& b : buildings) {
    for (const auto& t : b.triangles) {
      const Eigen::Vector3d& p0 = b.vertices[t[0]];
      const Eigen::Vector3d& p1 = b.vertices[t[1]];
      const Eigen::Vector3d& p2 = b.vertices[t[2]];
      const Eigen::Vector3d mn = p0.cwiseMin(p1).cwiseMin(p2), mx = p0.cwiseMax(p1).cwiseMax(p2);
      const std::int64_t ix0 = std::max<std::int64_t>(0, key_of(mn.x(), r) - g.k0[0]);
      const std::int64_t ix1 = std::min<std::int64_t>(g.n[0] - 1, key_of(mx.x(), r) - g.k0[0]);
      const std::int64_t iy0 = std::max<std::int64_t>(0, key_of(mn.y(), r) - g.k0[1]);
      const std::int64_t iy1 = std::min<std::int64_t>(g.n[1] - 1, key_of(mx.y(), r) - g.k0[1]);
      for (std::int64_t iy = iy0; iy <= iy1; ++iy) {
        const double y_lo = g.centre(1, iy) - 0.5 * r, y_hi = y_lo + r;
        for (std::int64_t ix = ix0; ix <= ix1; ++ix) {
          const double x_lo = g.centre(0, ix) - 0.5 * r, x_hi = x_lo + r;
          poly.assign({p0, p1, p2});
          clip(poly, 0, x_lo, true);
          if (poly.empty()) continue;
          clip(poly, 0, x_hi, false);
          if (poly.empty()) continue;
          clip(poly, 1, y_lo, true);
          if (poly.empty()) continue;
          clip(poly, 1, y_hi, false);
          if (poly.empty()) continue;
          // The triangle must reach into the open column, not just touch its side: a face
          // lying on a cell boundary belongs to neither cell (solids are filled by parity).
          double xmn = poly[0].x(), xmx = xmn, ymn = poly[0].y(), ymx = ymn;
          double zmin = poly[0].z(), zmax = poly[0].z();
          for (const auto& p : poly) {
            xmn = std::min(xmn, p.x());
            xmx = std::max(xmx, p.x());
            ymn = std::min(ymn, p.y());
            ymx = std::max(ymx, p.y());
            zmin = std::min(zmin, p.z());
            zmax = std::max(zmax, p.z());
          }
          if (!(xmx > x_lo && xmn < x_hi && ymx > y_lo && ymn < y_hi)) continue;
          // Cells k whose open z-interval (k r, (k+1) r) meets [zmin, zmax].
          const double lo_cell = zmin / r, hi_cell = zmax / r;
          const std::int64_t a =
              static_cast<std::int64_t>(std::floor(lo_cell)) + kKeyOffset - g.k0[2];
          const std::int64_t c =
              static_cast<std::int64_t>(std::ceil(hi_cell)) - 1 + kKeyOffset - g.k0[2];
          if (c < a) continue;  // flat and exactly on a boundary
          g.set_column_range(ix, iy, a, c);
        }
      }
    }
  }
}

/// Height of the terrain's highest surface over each column centre (NaN where it has none).
std::vector<double> terrain_heights(const std::vector<Building>& terrain, const DenseGrid& g) {
  std::vector<double> h(static_cast<std::size_t>(g.n[0] * g.n[1]),
                        std::numeric_limits<double>::quiet_NaN());
  for (const auto& t : terrain) {
    for (const auto& tri : t.triangles) {
      for_each_column_under(t.vertices[tri[0]], t.vertices[tri[1]], t.vertices[tri[2]], g,
                            [&](std::int64_t ix, std::int64_t iy, double z) {
                              double& cell = h[static_cast<std::size_t>(iy * g.n[0] + ix)];
                              if (!(cell >= z)) cell = z;  // NaN or lower
                            });
    }
  }
  return h;
}

void fill_ground(DenseGrid& g, double ground_z, const std::vector<Building>& terrain) {
  const std::vector<double> heights =
      terrain.empty() ? std::vector<double>{} : terrain_heights(terrain, g);
  // Cells whose centre is below the ground (the terrain where it covers the column).
  auto top_cell = [&](double z) {
    return static_cast<std::int64_t>(std::ceil(z / g.res - 0.5)) - 1 + kKeyOffset - g.k0[2];
  };
  const std::int64_t flat_top = top_cell(ground_z);
  for (std::int64_t iy = 0; iy < g.n[1]; ++iy)
    for (std::int64_t ix = 0; ix < g.n[0]; ++ix) {
      const double h =
          heights.empty() ? ground_z : heights[static_cast<std::size_t>(iy * g.n[0] + ix)];
      g.set_column_range(ix, iy, 0, std::isnan(h) ? flat_top : top_cell(h));
    }
}

DenseGrid rasterise(const std::vector<Building>& buildings, const VoxelizeOptions& o) {
  DenseGrid g = make_grid(buildings, o);
  fill_interiors(buildings, g);
  fill_surfaces(buildings, g);
  fill_ground(g, o.ground_z_m, o.terrain);
  return g;
}

/// OcTree with access to its protected node store, to create pruned leaves directly.
class BulkOcTree : public octomap::OcTree {
 public:
  explicit BulkOcTree(double res) : octomap::OcTree(res) {}

  void build(const DenseGrid& g) {
    pyramid_.clear();
    build_pyramid(g);
    occ_ = getClampingThresMaxLog();
    free_ = getClampingThresMinLog();
    const BlockState s = state(g, kTreeDepth, 0, 0, 0);
    if (s == kUnknownBlock) return;
    root = new octomap::OcTreeNode();
    tree_size = 1;
    size_changed = true;
    fill(g, root, kTreeDepth, 0, 0, 0, s);
    updateInnerOccupancy();
  }

 private:
  // pyramid_[l] holds the states of blocks of 2^l cells per axis over the dense grid.
  std::vector<std::vector<std::uint8_t>> pyramid_;
  std::array<std::array<std::int64_t, 3>, kPyramidLevels + 1> dims_{};
  float occ_ = 0, free_ = 0;
  const DenseGrid* grid_ = nullptr;

  /// State of block (x, y, z) of pyramid level l, in that level's block indices.
  std::uint8_t cell_state(int l, std::int64_t x, std::int64_t y, std::int64_t z) const {
    const DenseGrid& g = *grid_;
    if (l == 0) return g.get(g.index(x, y, z)) ? kOccBlock : kFreeBlock;
    if (l == 1) {
      // Two z-bits per column, aligned to 2: read four columns.
      bool all_set = true, all_clear = true;
      for (std::int64_t c = 0; c < 4; ++c) {
        const std::size_t i = g.index(2 * x + (c & 1), 2 * y + (c >> 1), 2 * z);
        const unsigned pair = static_cast<unsigned>((g.bits[i >> 6] >> (i & 63)) & 0x3u);
        all_set &= pair == 0x3u;
        all_clear &= pair == 0;
      }
      return all_set ? kOccBlock : (all_clear ? kFreeBlock : kMixed);
    }
    const auto& d = dims_[static_cast<std::size_t>(l)];
    return pyramid_[static_cast<std::size_t>(l)]
                   [static_cast<std::size_t>((y * d[0] + x) * d[2] + z)];
  }

  void build_pyramid(const DenseGrid& g) {
    // Levels 0 and 1 are read from the bit grid on demand; levels 2.. are stored (one byte
    // per block of 4^3 cells and up), which keeps the pyramid at 1/64 byte per cell.
    pyramid_.assign(kPyramidLevels + 1, {});
    dims_[0] = g.n;
    dims_[1] = {g.n[0] / 2, g.n[1] / 2, g.n[2] / 2};
    grid_ = &g;
    {
      auto& nd = dims_[2];
      nd = {g.n[0] / 4, g.n[1] / 4, g.n[2] / 4};
      auto& cur = pyramid_[2];
      cur.resize(static_cast<std::size_t>(nd[0] * nd[1] * nd[2]));
      for (std::int64_t y = 0; y < nd[1]; ++y)
        for (std::int64_t x = 0; x < nd[0]; ++x)
          for (std::int64_t z = 0; z < nd[2]; ++z) {
            // 16 columns of 4 z-bits each; 4 bits aligned to 4 never straddle a word.
            bool all_set = true, all_clear = true;
            for (std::int64_t c = 0; c < 16 && (all_set || all_clear); ++c) {
              const std::size_t i = g.index(4 * x + (c & 3), 4 * y + (c >> 2), 4 * z);
              const unsigned nibble = static_cast<unsigned>((g.bits[i >> 6] >> (i & 63)) & 0xFu);
              all_set &= nibble == 0xFu;
              all_clear &= nibble == 0;
            }
            cur[static_cast<std::size_t>((y * nd[0] + x) * nd[2] + z)] =
                all_set ? kOccBlock : (all_clear ? kFreeBlock : kMixed);
          }
    }
    for (int l = 3; l <= kPyramidLevels; ++l) {
      const auto& d = dims_[static_cast<std::size_t>(l - 1)];
      auto& nd = dims_[static_cast<std::size_t>(l)];
      nd = {d[0] / 2, d[1] / 2, d[2] / 2};
      auto& cur = pyramid_[static_cast<std::size_t>(l)];
      cur.resize(static_cast<std::size_t>(nd[0] * nd[1] * nd[2]));
      for (std::int64_t y = 0; y < nd[1]; ++y)
        for (std::int64_t x = 0; x < nd[0]; ++x)
          for (std::int64_t z = 0; z < nd[2]; ++z) {
            std::uint8_t s = cell_state(l - 1, 2 * x, 2 * y, 2 * z);
            for (int c = 1; c < 8 && s != kMixed; ++c) {
              const std::int64_t cx = 2 * x + (c & 1), cy = 2 * y + ((c >> 1) & 1),
                                 cz = 2 * z + ((c >> 2) & 1);
              if (cell_state(l - 1, cx, cy, cz) != s) s = kMixed;
            }
            cur[static_cast<std::size_t>((y * nd[0] + x) * nd[2] + z)] = s;
          }
    }
  }

  /// State of the block of 2^level keys per axis starting at key (kx, ky, kz).
  BlockState state(const DenseGrid& g, int level, std::int64_t kx, std::int64_t ky,
                   std::int64_t kz) const {
    const std::int64_t size = std::int64_t{1} << level;
    // Entirely outside the dense grid: unknown.
    if (kx + size <= g.k0[0] || ky + size <= g.k0[1] || kz + size <= g.k0[2] ||
        kx >= g.k0[0] + g.n[0] || ky >= g.k0[1] + g.n[1] || kz >= g.k0[2] + g.n[2])
      return kUnknownBlock;
    if (level <= kPyramidLevels) {
      // Inside the grid (aligned: the grid starts and ends on 2^kPyramidLevels boundaries).
      return static_cast<BlockState>(cell_state(level, (kx - g.k0[0]) >> level,
                                                (ky - g.k0[1]) >> level, (kz - g.k0[2]) >> level));
    }
    const std::int64_t half = size / 2;
    BlockState s = state(g, level - 1, kx, ky, kz);
    for (int c = 1; c < 8 && s != kMixed; ++c) {
      const BlockState sc = state(g, level - 1, kx + ((c & 1) ? half : 0),
                                  ky + ((c & 2) ? half : 0), kz + ((c & 4) ? half : 0));
      if (sc != s) s = kMixed;
    }
    return s;
  }

  void fill(const DenseGrid& g, octomap::OcTreeNode* node, int level, std::int64_t kx,
            std::int64_t ky, std::int64_t kz, BlockState s) {
    if (s == kOccBlock || s == kFreeBlock) {
      node->setLogOdds(s == kOccBlock ? occ_ : free_);
      return;
    }
    // Mixed: OctoMap's child index is bit 0 = x, bit 1 = y, bit 2 = z (computeChildIdx).
    const std::int64_t half = std::int64_t{1} << (level - 1);
    for (unsigned c = 0; c < 8; ++c) {
      const std::int64_t cx = kx + ((c & 1) ? half : 0), cy = ky + ((c & 2) ? half : 0),
                         cz = kz + ((c & 4) ? half : 0);
      const BlockState sc = state(g, level - 1, cx, cy, cz);
      if (sc == kUnknownBlock) continue;
      octomap::OcTreeNode* child = createNodeChild(node, c);
      fill(g, child, level - 1, cx, cy, cz, sc);
    }
  }
};

}  // namespace

std::shared_ptr<octomap::OcTree> voxelize(const std::vector<Building>& buildings,
                                          const VoxelizeOptions& options) {
  const DenseGrid g = rasterise(buildings, options);
  auto tree = std::make_shared<BulkOcTree>(options.resolution_m);
  tree->build(g);
  return tree;
}

std::shared_ptr<octomap::OcTree> voxelize_with_update_node(const std::vector<Building>& buildings,
                                                           const VoxelizeOptions& options) {
  const DenseGrid g = rasterise(buildings, options);
  auto tree = std::make_shared<octomap::OcTree>(options.resolution_m);
  for (std::int64_t ky = g.lo[1]; ky <= g.hi[1]; ++ky)
    for (std::int64_t kx = g.lo[0]; kx <= g.hi[0]; ++kx)
      for (std::int64_t kz = g.lo[2]; kz <= g.hi[2]; ++kz) {
        const bool occ = g.get(g.index(kx - g.k0[0], ky - g.k0[1], kz - g.k0[2]));
        const octomap::OcTreeKey key(static_cast<octomap::key_type>(kx),
                                     static_cast<octomap::key_type>(ky),
                                     static_cast<octomap::key_type>(kz));
        // One update to the clamping bound: the same values the bulk path stores.
        tree->updateNode(key, occ ? tree->getClampingThresMaxLog() : tree->getClampingThresMinLog(),
                         true);
      }
  tree->updateInnerOccupancy();
  tree->prune();
  return tree;
}

}  // namespace helio::mapping
