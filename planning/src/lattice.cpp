#include "helio/planning/lattice.hpp"

#include "helio/mapping/errors.hpp"

#include <algorithm>
#include <atomic>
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

namespace {

std::uint64_t next_uid() {
  static std::atomic<std::uint64_t> counter{0};
  return ++counter;
}

constexpr std::size_t kBlockNodes = 4096;  // 16^3

/// The shared constant blocks: every node blocked, every node open air (free + kOpen).
const std::uint8_t* uniform_block(std::uint8_t value) {
  static const auto blocks = [] {
    std::array<std::array<std::uint8_t, kBlockNodes>, 2> b{};
    b[1].fill(3);
    return b;
  }();
  return blocks[value ? 1 : 0].data();
}

}  // namespace

Lattice::Lattice(const shadow::Environment& env, const LatticeSpec& spec,
                 const std::function<bool(const Eigen::Vector3d&)>& extra_blocked)
    : spec_(spec),
      res_(spec.resolution_m),
      uid_(next_uid()),
      env_(&env),
      extra_blocked_(extra_blocked) {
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
  // 2^32 - 1 at most: node ids are uint32 and the searches use UINT32_MAX as "no node".
  if (total > double(std::numeric_limits<std::uint32_t>::max()))
    throw RangeError("lattice: " + std::to_string(total) + " nodes exceed the limit of 2^32 - 1");
  size_ = static_cast<std::uint32_t>(total);
  bx_ = (nx_ + kBlockMask) >> kBlockBits;
  by_ = (ny_ + kBlockMask) >> kBlockBits;
  bz_ = (nz_ + kBlockMask) >> kBlockBits;
  blocks_.assign(std::size_t(bx_) * std::size_t(by_) * std::size_t(bz_), nullptr);

  const auto& moves = lattice_moves();
  // Required 3x3x3 neighbourhood bits of each move: its bounding box (bit (dz+1)*9+(dy+1)*3+dx+1).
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
    required_[m] = bits;
  }
  // Past kAutoLazyNodes an eager lattice would spend minutes and gigabytes on nodes no search
  // reaches (a city at 2 m is ~10^9 nodes), so it is lazy whatever the spec says.
  if (!spec.lazy && size_ <= kAutoLazyNodes)
    for (std::size_t blk = 0; blk < blocks_.size(); ++blk) evaluate_block(blk);
}

Lattice::Lattice(const Lattice& o)
    : spec_(o.spec_),
      res_(o.res_),
      origin_(o.origin_),
      nx_(o.nx_),
      ny_(o.ny_),
      nz_(o.nz_),
      size_(o.size_),
      bx_(o.bx_),
      by_(o.by_),
      bz_(o.bz_),
      uid_(next_uid()),
      env_(o.env_),
      extra_blocked_(o.extra_blocked_),
      blocks_(o.blocks_),
      stored_(o.stored_),
      evaluated_(o.evaluated_),
      offset_(o.offset_),
      length_m_(o.length_m_),
      required_(o.required_) {}

Lattice& Lattice::operator=(const Lattice& o) {
  if (this != &o) {
    Lattice copy(o);
    *this = std::move(copy);
  }
  return *this;
}

bool Lattice::node_free_in_env(int i, int j, int k) const {
  const Eigen::Vector3d p = origin_ + res_ * Eigen::Vector3d(i, j, k);
  if (env_->occupied(p)) return false;
  if (spec_.clearance_m > 0 && !(env_->clearance(p) >= spec_.clearance_m)) return false;
  return !(extra_blocked_ && extra_blocked_(p));
}

// Evaluates block b: the free bit of its nodes and of the one-node shell around it (from
// neighbouring blocks already evaluated, else from the environment), then bit kOpen where the
// whole 3x3x3 neighbourhood is free and inside.
const std::uint8_t* Lattice::evaluate_block(std::size_t b) const {
  const int bi = int(b % std::size_t(bx_)), bj = int(b / std::size_t(bx_) % std::size_t(by_));
  const int bk = int(b / std::size_t(bx_) / std::size_t(by_));
  const int i0 = bi * kBlock, j0 = bj * kBlock, k0 = bk * kBlock;
  constexpr int P = kBlock + 2;  // padded edge
  std::array<std::uint8_t, P * P * P> pad{};
  for (int z = 0; z < P; ++z)
    for (int y = 0; y < P; ++y)
      for (int x = 0; x < P; ++x) {
        const int i = i0 + x - 1, j = j0 + y - 1, k = k0 + z - 1;
        if (!inside(i, j, k)) continue;
        const bool in_block =
            x >= 1 && y >= 1 && z >= 1 && x <= kBlock && y <= kBlock && z <= kBlock;
        const std::size_t nb =
            (std::size_t(k >> kBlockBits) * std::size_t(by_) + std::size_t(j >> kBlockBits)) *
                std::size_t(bx_) +
            std::size_t(i >> kBlockBits);
        const std::uint8_t* other = in_block ? nullptr : blocks_[nb];
        pad[std::size_t((z * P + y) * P + x)] =
            other ? (other[((k & kBlockMask) << 8) | ((j & kBlockMask) << 4) | (i & kBlockMask)] &
                     kFree)
                  : std::uint8_t(node_free_in_env(i, j, k) ? 1 : 0);
      }
  std::array<std::uint8_t, kBlockNodes> out{};
  bool all_zero = true, all_open = true;
  for (int z = 0; z < kBlock; ++z)
    for (int y = 0; y < kBlock; ++y)
      for (int x = 0; x < kBlock; ++x) {
        std::uint8_t v = pad[std::size_t(((z + 1) * P + y + 1) * P + x + 1)];
        if (v) {
          bool open = true;
          for (int dz = 0; dz < 3 && open; ++dz)
            for (int dy = 0; dy < 3 && open; ++dy)
              for (int dx = 0; dx < 3; ++dx)
                if (!pad[std::size_t(((z + dz) * P + y + dy) * P + x + dx)]) {
                  open = false;
                  break;
                }
          if (open) v |= kOpen;
        }
        out[std::size_t((z << 8) | (y << 4) | x)] = v;
        all_zero = all_zero && v == 0;
        all_open = all_open && v == (kFree | kOpen);
      }
  ++evaluated_;
  if (all_zero || all_open) return blocks_[b] = uniform_block(all_open ? 1 : 0);
  auto stored = std::make_shared<std::uint8_t[]>(kBlockNodes);
  std::copy(out.begin(), out.end(), stored.get());
  stored_.push_back(stored);
  return blocks_[b] = stored.get();
}

std::uint32_t Lattice::mask_from_neighbours(int i, int j, int k) const {
  std::uint32_t nb = 0;
  const int li = i & kBlockMask, lj = j & kBlockMask, lk = k & kBlockMask;
  if (li >= 1 && lj >= 1 && lk >= 1 && li < kBlockMask && lj < kBlockMask && lk < kBlockMask) {
    // The neighbourhood lies inside this node's block (already evaluated by cell()).
    const std::size_t b =
        (std::size_t(k >> kBlockBits) * std::size_t(by_) + std::size_t(j >> kBlockBits)) *
            std::size_t(bx_) +
        std::size_t(i >> kBlockBits);
    const std::uint8_t* blk = blocks_[b];
    const int c = (lk << 8) | (lj << 4) | li;
    for (int dz = -1, bit = 0; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx, ++bit)
          nb |= std::uint32_t(blk[c + dz * 256 + dy * 16 + dx] & kFree) << bit;
  } else {
    for (int dz = -1, bit = 0; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx, ++bit)
          if (inside(i + dx, j + dy, k + dz))
            nb |= std::uint32_t(cell(i + dx, j + dy, k + dz) & kFree) << bit;
  }
  std::uint32_t mask = 0;
  for (std::size_t m = 0; m < 26; ++m)
    mask |= std::uint32_t((nb & required_[m]) == required_[m]) << m;
  return mask;
}

std::size_t Lattice::memory_bytes() const {
  return sizeof(Lattice) + blocks_.size() * sizeof(const std::uint8_t*) +
         stored_.size() * (kBlockNodes + sizeof(std::shared_ptr<const std::uint8_t[]>));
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
