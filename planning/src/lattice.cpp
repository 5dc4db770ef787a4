#include "helio/planning/lattice.hpp"

#include "helio/mapping/errors.hpp"

#include <cmath>
#include <limits>
#include <string>

namespace helio::planning {

const std::array<Move, 26>& lattice_moves() {
  static const std::array<Move, 26> moves = [] {
    std::array<Move, 26> m{};
    std::size_t n = 0;
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          if (dx == 0 && dy == 0 && dz == 0) continue;
          m[n++] = Move{dx, dy, dz, std::sqrt(double(dx * dx + dy * dy + dz * dz))};
        }
    return m;
  }();
  return moves;
}

Lattice::Lattice(const shadow::Environment& env, const LatticeSpec& spec,
                 const std::function<bool(const Eigen::Vector3d&)>& extra_blocked)
    : spec_(spec), res_(spec.resolution_m) {
  if (!(res_ > 0) || !std::isfinite(res_))
    throw RangeError("lattice: resolution_m = " + std::to_string(res_) + " must be > 0");
  const auto box = env.bounds();
  const double z_lo = std::max(spec.z_min_m, box.min().z());
  const double z_hi = std::min(spec.z_max_m, box.max().z());
  if (!(z_hi >= z_lo))
    throw RangeError("lattice: altitude band [" + std::to_string(spec.z_min_m) + ", " +
                     std::to_string(spec.z_max_m) + "] m does not meet the environment bounds");
  origin_ = Eigen::Vector3d(box.min().x() + res_ / 2, box.min().y() + res_ / 2, z_lo);
  nx_ = static_cast<int>(std::floor((box.max().x() - box.min().x()) / res_));
  ny_ = static_cast<int>(std::floor((box.max().y() - box.min().y()) / res_));
  nz_ = static_cast<int>(std::floor((z_hi - z_lo) / res_ + 1e-9)) + 1;
  if (nx_ < 1 || ny_ < 1)
    throw RangeError("lattice: environment bounds are smaller than one cell of " +
                     std::to_string(res_) + " m");
  const double total = double(nx_) * double(ny_) * double(nz_);
  if (total > double(std::numeric_limits<std::int32_t>::max()))
    throw RangeError("lattice: " + std::to_string(total) + " nodes exceed the limit of 2^31");

  const std::size_t n = static_cast<std::size_t>(total);
  free_.assign(n, 0);
  for (int k = 0; k < nz_; ++k)
    for (int j = 0; j < ny_; ++j)
      for (int i = 0; i < nx_; ++i) {
        const Eigen::Vector3d p = origin_ + res_ * Eigen::Vector3d(i, j, k);
        bool ok = !env.occupied(p);
        if (ok && spec.clearance_m > 0) ok = env.clearance(p) >= spec.clearance_m;
        if (ok && extra_blocked) ok = !extra_blocked(p);
        free_[index(i, j, k)] = ok ? 1 : 0;
      }

  const auto& moves = lattice_moves();
  // Required 3x3x3 neighbourhood bits of each move: its bounding box (bit (dz+1)*9+(dy+1)*3+dx+1).
  std::array<std::uint32_t, 26> required{};
  for (std::size_t m = 0; m < 26; ++m) {
    const auto& mv = moves[m];
    offset_[m] = (std::int64_t(mv.dz) * ny_ + mv.dy) * nx_ + mv.dx;
    length_m_[m] = mv.length_cells * res_;
    std::uint32_t bits = 0;
    for (int sz = 0; sz <= (mv.dz != 0); ++sz)
      for (int sy = 0; sy <= (mv.dy != 0); ++sy)
        for (int sx = 0; sx <= (mv.dx != 0); ++sx) {
          if (sx == 0 && sy == 0 && sz == 0) continue;  // the source itself
          bits |= 1u << ((sz * mv.dz + 1) * 9 + (sy * mv.dy + 1) * 3 + (sx * mv.dx + 1));
        }
    required[m] = bits;
  }
  mask_.assign(n, 0);
  for (int k = 0; k < nz_; ++k)
    for (int j = 0; j < ny_; ++j)
      for (int i = 0; i < nx_; ++i) {
        const std::uint32_t v = index(i, j, k);
        if (!free_[v]) continue;
        std::uint32_t nb = 0;
        for (int dz = -1; dz <= 1; ++dz)
          for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx)
              if (inside(i + dx, j + dy, k + dz) && free(i + dx, j + dy, k + dz))
                nb |= 1u << ((dz + 1) * 9 + (dy + 1) * 3 + (dx + 1));
        std::uint32_t mask = 0;
        for (std::size_t m = 0; m < 26; ++m)
          if ((nb & required[m]) == required[m]) mask |= 1u << m;
        mask_[v] = mask;
      }
}

std::optional<std::uint32_t> Lattice::nearest_node(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d c = (p - origin_) / res_;
  const int i = static_cast<int>(std::lround(c.x()));
  const int j = static_cast<int>(std::lround(c.y()));
  const int k = static_cast<int>(std::lround(c.z()));
  if (!std::isfinite(c.x()) || !std::isfinite(c.y()) || !std::isfinite(c.z()) || !inside(i, j, k))
    return std::nullopt;
  return index(i, j, k);
}

double Lattice::octile_m(std::uint32_t a, std::uint32_t b) const {
  const auto ca = coords(a), cb = coords(b);
  return res_ * octile_cells(cb.x() - ca.x(), cb.y() - ca.y(), cb.z() - ca.z());
}

bool Lattice::line_of_sight(std::uint32_t a, std::uint32_t b) const {
  // Amanatides & Woo (1987) voxel walk in cell units, extended to a supercover: cells are the
  // unit cubes centred on nodes; when several axes cross a cell face at the same parameter
  // (the segment runs through an edge or a corner), every cell sharing that edge/corner is
  // tested. Segment endpoints are node centres.
  const Eigen::Vector3i ca = coords(a), cb = coords(b);
  if (!free(a) || !free(b)) return false;
  const Eigen::Vector3i d = cb - ca;
  Eigen::Vector3i cell = ca, step;
  Eigen::Vector3d t_max, t_delta;
  for (int ax = 0; ax < 3; ++ax) {
    step[ax] = d[ax] > 0 ? 1 : (d[ax] < 0 ? -1 : 0);
    if (step[ax] == 0) {
      t_max[ax] = std::numeric_limits<double>::infinity();
      t_delta[ax] = std::numeric_limits<double>::infinity();
    } else {
      t_delta[ax] = 1.0 / std::abs(d[ax]);
      t_max[ax] = 0.5 * t_delta[ax];  // first face at half a cell from the centre
    }
  }
  const double eps = 1e-12;
  auto cell_free = [&](const Eigen::Vector3i& c) {
    return inside(c.x(), c.y(), c.z()) && free(c.x(), c.y(), c.z());
  };
  while (cell != cb) {
    const double t = t_max.minCoeff();
    if (t > 1.0 + eps) break;
    int tied[3], nt = 0;
    for (int ax = 0; ax < 3; ++ax)
      if (t_max[ax] <= t + eps) tied[nt++] = ax;
    // All cells reached by stepping a non-empty proper subset of the tied axes are touched.
    for (int s = 1; s < (1 << nt) - 1; ++s) {
      Eigen::Vector3i c = cell;
      for (int q = 0; q < nt; ++q)
        if (s & (1 << q)) c[tied[q]] += step[tied[q]];
      if (!cell_free(c)) return false;
    }
    for (int q = 0; q < nt; ++q) {
      cell[tied[q]] += step[tied[q]];
      t_max[tied[q]] += t_delta[tied[q]];
    }
    if (!cell_free(cell)) return false;
  }
  return true;
}

}  // namespace helio::planning
