// A 3D planning lattice over an environment: nodes at cell centres of a regular grid at the
// planning resolution, an altitude band, a clearance margin, 26-connected moves that cost their
// length, no corner cutting.
#pragma once

#include "helio/shadow/environment.hpp"

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <vector>

namespace helio::planning {

/// How the lattice is laid over the environment.
struct LatticeSpec {
  double resolution_m = 5.0;  ///< Node spacing, m, > 0.
  double clearance_m = 0.0;   ///< A node is free only if env.clearance >= this, m (0: off).
  double z_min_m = 40.0;      ///< Altitude band, m; layers z_min + k * resolution <= z_max.
  double z_max_m = 200.0;
  /// Evaluate node blocks on first access instead of in the constructor (see Lattice).
  /// Lattices of more than kAutoLazyNodes nodes are lazy whatever this says.
  bool lazy = false;
};

/// Node count above which a Lattice is always lazy (2^27, about 134 M nodes: the eager build
/// of a 896 x 390 x 255 voxel map, 89 M nodes, takes ~4 s; a city at 2 m has ~10^9 nodes).
inline constexpr std::uint32_t kAutoLazyNodes = 1u << 27;

/// One of the 26 lattice moves.
struct Move {
  int dx = 0, dy = 0, dz = 0;
  double length_cells = 1;  ///< 1, sqrt(2) or sqrt(3).
};

/// The 26 moves, ordered by (dz, dy, dx) from -1 to 1, centre skipped.
const std::array<Move, 26>& lattice_moves();

/// Regular lattice. Node (i, j, k) sits at origin + (i, j, k) * resolution with
/// origin = (min.x + r/2, min.y + r/2, max(z_min, min.z)). Node ids are flat indices
/// (k * ny + j) * nx + i. Limits: at most 2^32 - 1 nodes.
///
/// Bit m of move_mask(v) is set iff move m leads to a free node and every node of the move's
/// bounding box (2, 4 or 8 nodes) is free (no corner cutting).
///
/// Storage: blocks of 16 x 16 x 16 nodes, one byte per node (bit 0: free; bit 1: free with all
/// 26 neighbours free and inside, so move_mask is all 26 moves). Other masks are computed on
/// the fly from the 3x3x3 neighbourhood's free bits. A block whose nodes are all blocked, or
/// all open air (bit 1 everywhere), is not stored: it points at one shared constant block. So
/// the lattice costs at most 1 byte per node plus 8 bytes per 4096 nodes, and much less over
/// solid ground and open sky.
///
/// Eager (default up to kAutoLazyNodes nodes): every block is evaluated in the constructor
/// (env.occupied, clearance and extra_blocked at every node and at the one-node shell around each
/// block). Lazy (LatticeSpec::lazy): nothing is evaluated up front; a block is evaluated on the
/// first free()/move_mask() that reads it, so the lattice's memory and set-up cost follow the
/// region searches explore. A lazy lattice keeps a pointer to env and a copy of extra_blocked: both
/// (and whatever extra_blocked captures) must outlive it.
///
/// Thread safety: an eager lattice is immutable after construction and may be read from many
/// threads. A lazy lattice mutates its block table on reads: use it from one thread at a time
/// (the server builds one lattice per plan request, server/src/plan_method.cpp).
class Lattice {
 public:
  /// extra_blocked (optional) marks more nodes as not free (e.g. no-fly zones).
  /// Throws helio::RangeError for a non-positive resolution, an empty altitude band or more
  /// than 2^32 - 1 nodes.
  Lattice(const shadow::Environment& env, const LatticeSpec& spec,
          const std::function<bool(const Eigen::Vector3d&)>& extra_blocked = {});

  int nx() const { return nx_; }
  int ny() const { return ny_; }
  int nz() const { return nz_; }
  std::uint32_t size() const { return size_; }
  double resolution() const { return res_; }
  const Eigen::Vector3d& origin() const { return origin_; }
  const LatticeSpec& spec() const { return spec_; }
  /// A number no other Lattice object of this process has (copies included): lets caches
  /// keyed on a lattice tell a new lattice at a reused address from the old one.
  std::uint64_t uid() const { return uid_; }

  std::uint32_t index(int i, int j, int k) const {
    return static_cast<std::uint32_t>((static_cast<std::int64_t>(k) * ny_ + j) * nx_ + i);
  }
  Eigen::Vector3i coords(std::uint32_t v) const {
    const int i = static_cast<int>(v % static_cast<std::uint32_t>(nx_));
    const std::uint32_t r = v / static_cast<std::uint32_t>(nx_);
    return {i, static_cast<int>(r % static_cast<std::uint32_t>(ny_)),
            static_cast<int>(r / static_cast<std::uint32_t>(ny_))};
  }
  bool inside(int i, int j, int k) const {
    return i >= 0 && j >= 0 && k >= 0 && i < nx_ && j < ny_ && k < nz_;
  }
  Eigen::Vector3d position(std::uint32_t v) const {
    const auto c = coords(v);
    return origin_ + res_ * c.cast<double>();
  }
  bool free(std::uint32_t v) const {
    const auto c = coords(v);
    return (cell(c.x(), c.y(), c.z()) & kFree) != 0;
  }
  /// Unchecked: free(i,j,k) for coordinates known to be inside.
  bool free(int i, int j, int k) const { return (cell(i, j, k) & kFree) != 0; }
  std::uint32_t move_mask(std::uint32_t v) const {
    const auto c = coords(v);
    return move_mask(c.x(), c.y(), c.z());
  }
  /// move_mask of the node at (i, j, k), known to be inside (saves the divisions of coords()).
  std::uint32_t move_mask(int i, int j, int k) const {
    const std::uint8_t b = cell(i, j, k);
    if (b & kOpen) return kAllMoves;
    if (!(b & kFree)) return 0;
    return mask_from_neighbours(i, j, k);
  }
  /// Index offset of move m (valid when the move's bit is set).
  std::int64_t offset(int m) const { return offset_[static_cast<std::size_t>(m)]; }
  /// Length of move m, metres.
  double move_length_m(int m) const { return length_m_[static_cast<std::size_t>(m)]; }

  /// Nearest node to p (rounding), or nullopt when p is outside the lattice box by more than
  /// half a cell. Does not check freedom.
  std::optional<std::uint32_t> nearest_node(const Eigen::Vector3d& p) const;

  /// True iff every cell touched by the segment between the centres of a and b is free
  /// (3D supercover walk: where the segment passes exactly through an edge or corner, all cells
  /// sharing it are checked).
  bool line_of_sight(std::uint32_t a, std::uint32_t b) const;

  /// 2D/3D octile distance between nodes, metres: a lower bound on any lattice path length.
  double octile_m(std::uint32_t a, std::uint32_t b) const;

  /// Bytes this lattice holds now: the object, the block table (one pointer per block of 4096
  /// nodes) and per stored block its 4096 bytes and its shared_ptr (the shared constant
  /// blocks, allocator overhead and spare vector capacity not counted).
  std::size_t memory_bytes() const;
  /// Blocks evaluated so far (stored or shared), and blocks stored (own memory).
  std::size_t blocks_evaluated() const { return evaluated_; }
  std::size_t blocks_stored() const { return stored_.size(); }
  std::size_t blocks_total() const { return blocks_.size(); }

 private:
  static constexpr int kBlockBits = 4, kBlock = 1 << kBlockBits, kBlockMask = kBlock - 1;
  static constexpr std::uint8_t kFree = 1, kOpen = 2;
  static constexpr std::uint32_t kAllMoves = (1u << 26) - 1;

  std::uint8_t cell(int i, int j, int k) const {
    const std::size_t b =
        (std::size_t(k >> kBlockBits) * std::size_t(by_) + std::size_t(j >> kBlockBits)) *
            std::size_t(bx_) +
        std::size_t(i >> kBlockBits);
    const std::uint8_t* blk = blocks_[b];
    if (!blk) blk = evaluate_block(b);
    return blk[((k & kBlockMask) << (2 * kBlockBits)) | ((j & kBlockMask) << kBlockBits) |
               (i & kBlockMask)];
  }
  const std::uint8_t* evaluate_block(std::size_t b) const;
  std::uint32_t mask_from_neighbours(int i, int j, int k) const;
  bool node_free_in_env(int i, int j, int k) const;

  LatticeSpec spec_;
  double res_ = 1;
  Eigen::Vector3d origin_;
  int nx_ = 0, ny_ = 0, nz_ = 0;
  std::uint32_t size_ = 0;
  int bx_ = 0, by_ = 0, bz_ = 0;  // blocks per axis
  std::uint64_t uid_ = 0;
  const shadow::Environment* env_ = nullptr;
  std::function<bool(const Eigen::Vector3d&)> extra_blocked_;
  // blocks_[b]: the block's bytes, or null while not evaluated (lazy). mutable: a lazy lattice
  // fills it on reads (one thread at a time, see above).
  mutable std::vector<const std::uint8_t*> blocks_;
  mutable std::vector<std::shared_ptr<const std::uint8_t[]>> stored_;
  mutable std::size_t evaluated_ = 0;
  std::array<std::int64_t, 26> offset_{};
  std::array<double, 26> length_m_{};
  std::array<std::uint32_t, 26> required_{};  // 3x3x3 neighbourhood bits each move needs

 public:
  Lattice(const Lattice& o);
  Lattice& operator=(const Lattice& o);
  Lattice(Lattice&&) noexcept = default;
  Lattice& operator=(Lattice&&) noexcept = default;
  ~Lattice() = default;
};

/// 3D octile distance in cells for coordinate differences (any signs).
inline double octile_cells(int dx, int dy, int dz) {
  int a = dx < 0 ? -dx : dx, b = dy < 0 ? -dy : dy, c = dz < 0 ? -dz : dz;
  if (a < b) std::swap(a, b);
  if (b < c) std::swap(b, c);
  if (a < b) std::swap(a, b);
  // a >= b >= c: c cube diagonals, (b - c) face diagonals, (a - b) straight moves.
  constexpr double kSqrt2 = 1.4142135623730951, kSqrt3 = 1.7320508075688772;
  return kSqrt3 * c + kSqrt2 * (b - c) + (a - b);
}

}  // namespace helio::planning
