#include "helio/planning/astar.hpp"

#include "helio/planning/radix_heap.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <functional>
#include <limits>
#include <queue>

namespace helio::planning {
namespace {

constexpr double kSqrt2 = 1.4142135623730951, kSqrt3 = 1.7320508075688772;

/// Length in cells of a path with n[0] straight, n[1] face-diagonal and n[2] cube-diagonal
/// moves. Always evaluated in this one order, so paths with the same counts get bit-identical
/// lengths whatever order their moves came in; that makes ties in f exact (see octile_f()).
/// (No -ffp-contract surprise: the build targets baseline x86-64, which has no FMA.)
inline double path_cells(std::uint32_t n0, std::uint32_t n1, std::uint32_t n2) {
  return double(n0) + double(n1) * kSqrt2 + double(n2) * kSqrt3;
}

/// g in move counts (straight, face-diagonal, cube-diagonal); see the header.
using MoveCounts = std::array<std::uint32_t, 3>;

constexpr std::uint32_t kAllMoves = (1u << 26) - 1;
/// Set in a node's dirs once it has been expanded with pruned successors: only such a node
/// can owe successors to a way in found after its expansion.
constexpr std::uint32_t kPrunedBit = 1u << 31;

/// The 26 moves as the inner loop reads them, for one lattice.
struct MoveTable {
  std::array<std::int64_t, 26> off{};  // flat index step
  std::array<int, 26> dx{}, dy{}, dz{};
  std::array<int, 26> kind{};  // 0 straight, 1 face diagonal, 2 cube diagonal
  // of_kind[k]: the moves of kind k. The search relaxes straight moves first, then face and
  // cube diagonals, so one expansion pushes its successors in ascending g (see BucketQueue).
  std::array<std::uint32_t, 3> of_kind{};
  // within[d]: the moves whose non-zero components are a subset of d's, with d's signs (d
  // itself included). The canonical successors after arriving by d, diagonal first.
  std::array<std::uint32_t, 26> within{};
  // Flat index steps to the 9 rows (dy, dz) in -1..1 around a node, for prefetching.
  std::array<std::int64_t, 9> row_offsets{};
};

// Always inlined (like the two helpers below): the table then lives in the search's own frame,
// and the hot loop measured as fast as with the tables written inline (bench_planning BM_AStar);
// out of line it was 3 % slower.
[[gnu::always_inline]] inline MoveTable make_move_table(const Lattice& lat) {
  MoveTable t;
  for (int m = 0; m < 26; ++m) {
    t.off[m] = lat.offset(m);
    const Move& mv = lattice_moves()[m];
    t.dx[m] = mv.dx;
    t.dy[m] = mv.dy;
    t.dz[m] = mv.dz;
    t.kind[m] = std::abs(mv.dx) + std::abs(mv.dy) + std::abs(mv.dz) - 1;
    t.of_kind[static_cast<std::size_t>(t.kind[m])] |= 1u << m;
  }
  for (int d = 0; d < 26; ++d)
    for (int e = 0; e < 26; ++e) {
      const Move& a = lattice_moves()[d];
      const Move& b = lattice_moves()[e];
      if ((b.dx == 0 || b.dx == a.dx) && (b.dy == 0 || b.dy == a.dy) && (b.dz == 0 || b.dz == a.dz))
        t.within[d] |= 1u << e;
    }
  const std::int64_t nx = lat.nx(), ny = lat.ny();
  for (int dz = -1, i = 0; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy) t.row_offsets[i++] = (std::int64_t(dz) * ny + dy) * nx;
  return t;
}

/// f = g + w h in cells, for g = n and the goal at (dx, dy, dz) cells away. The octile
/// heuristic is itself a move count (c cube diagonals, b - c face diagonals, a - b straight
/// moves for sorted |d| = a >= b >= c), so for w = 1 f is path_cells() of summed counts and two
/// nodes with equal f as real numbers get equal doubles: ties are exact, and the queue's
/// dive among them (BucketQueue) is well defined.
[[gnu::always_inline]] inline double octile_f(const MoveCounts& n, int dx, int dy, int dz,
                                              double w) {
  int a = dx < 0 ? -dx : dx, b = dy < 0 ? -dy : dy, c = dz < 0 ? -dz : dz;
  if (a < b) std::swap(a, b);
  if (b < c) std::swap(b, c);
  if (a < b) std::swap(a, b);
  const auto h0 = std::uint32_t(a - b), h1 = std::uint32_t(b - c), h2 = std::uint32_t(c);
  if (w == 1.0) return path_cells(n[0] + h0, n[1] + h1, n[2] + h2);
  return path_cells(n[0], n[1], n[2]) + w * path_cells(h0, h1, h2);
}

/// For a node whose 26 neighbours are all free (so the whole 3x3x3 cube is), the canonical
/// successors of its optimal incoming moves `in` (see the header).
[[gnu::always_inline]] inline std::uint32_t canonical_successors(std::uint32_t in,
                                                                 const MoveTable& t) {
  std::uint32_t out = 0;
  for (; in; in &= in - 1) out |= t.within[std::countr_zero(in)];
  return out;
}

/// Equal move counts, i.e. exactly equal lengths (written out: std::array's == became a
/// memcmp call in the hot loop).
[[gnu::always_inline]] inline bool same_counts(const MoveCounts& a, const MoveCounts& b) {
  return a[0] == b[0] && a[1] == b[1] && a[2] == b[2];
}

/// The path from s to goal, following each node's recorded incoming move backwards.
std::vector<std::uint32_t> trace_back(std::uint32_t s, std::uint32_t goal,
                                      const std::uint8_t* parent, const MoveTable& t) {
  std::vector<std::uint32_t> nodes;
  for (std::uint32_t v = goal;;
       v = static_cast<std::uint32_t>(std::int64_t(v) - t.off[parent[v]])) {
    nodes.push_back(v);
    if (v == s) break;
  }
  std::reverse(nodes.begin(), nodes.end());
  return nodes;
}

/// A queue entry: f and g in cells, the node, and for a re-expansion of a closed node the
/// incoming moves whose canonical successors are still to be generated (0: an expansion).
struct Entry {
  double f;
  double g;
  std::uint32_t v;
  std::uint32_t redo = 0;
};

/// Heap order on (f, g): a below b when a comes out later. A function object, so that the
/// heap algorithms inline it.
struct Later {
  bool operator()(const Entry& a, const Entry& b) const {
    return a.f > b.f || (a.f == b.f && a.g > b.g);
  }
};

class BinaryQueue {
 public:
  bool empty() const { return q_.empty(); }
  void push(double f, double g, std::uint32_t v, std::uint32_t redo = 0) {
    q_.push(Entry{f, g, v, redo});
  }
  Entry pop() {
    const Entry e = q_.top();
    q_.pop();
    return e;
  }

 private:
  std::priority_queue<Entry, std::vector<Entry>, Later> q_;
};

class RadixQueue {
 public:
  bool empty() const { return h_.empty(); }
  void push(double f, double, std::uint32_t v, std::uint32_t = 0) {
    // A consistent heuristic makes f monotone up to rounding; clamp ulp-level violations.
    std::uint64_t k = monotone_key(f);
    if (k < h_.last()) k = h_.last();
    h_.push(k, v);
  }
  Entry pop() { return Entry{0, 0, h_.pop().second}; }  // never a re-expansion (no pruning)

 private:
  RadixHeap<std::uint32_t> h_;
};

/// Bucket queue over f for a monotone search: bucket b holds keys in [b*width, (b+1)*width), a
/// circular array of them covers the largest step f can take in one relaxation, and the bucket
/// being popped is a binary heap on (f, then smaller g), so pops are in exact f order while
/// pushes into later buckets are appends.
///
/// Ties in f: a dive. Entries pushed at the f last popped from the heap (top_f_) go on a stack
/// (top_) when they are no shallower than its top, and the stack is popped before any heap entry
/// of that f. The search pushes each expansion's successors in ascending g, and they are deeper
/// than the expanded node, which was the stack's deepest: so the stack stays sorted, pops are
/// deepest first, and on a plateau of equal f (every node of the region of optimal paths in
/// open space, under the octile heuristic) the search follows one optimal path down to the goal
/// instead of expanding the plateau shallow first. Both stack operations are O(1); a heap on
/// (f, larger g) would sift each such push up to its root. Among equal f the order is thus not
/// (f, g)-lexicographic; A* needs only f order, and the canonical pruning, which needs every
/// optimal way into a node, gets the ways in found after the node's expansion through
/// re-expansions (ShortestPathSearch::search).
/// f never decreases by more than rounding for a consistent heuristic with weight <= 1; smaller
/// keys are clamped to the current bucket (as the radix heap does), which only a weighted
/// search (w > 1, not exact anyway) can cause.
class BucketQueue {
 public:
  BucketQueue(double width, double max_step) : inv_width_(1.0 / width) {
    const auto n = static_cast<std::size_t>(std::ceil(max_step * inv_width_)) + 2;
    buckets_.resize(std::bit_ceil(n));
    mask_ = buckets_.size() - 1;
  }
  bool empty() const { return size_ == 0; }
  void push(double f, double g, std::uint32_t v, std::uint32_t redo = 0) {
    ++size_;
    if (f == top_f_ && (top_.empty() || g >= top_.back().g)) {
      top_.push_back(Entry{f, g, v, redo});  // the dive (see above)
      return;
    }
    std::int64_t b = static_cast<std::int64_t>(f * inv_width_);
    if (size_ == 1 && current_.empty()) cur_ = b;  // first push, or restart after draining
    if (b <= cur_) {
      current_.push_back(Entry{f, g, v, redo});
      std::push_heap(current_.begin(), current_.end(), Later{});
    } else {
      buckets_[static_cast<std::size_t>(b) & mask_].push_back(Entry{f, g, v, redo});
    }
  }
  Entry pop() {
    --size_;
    // top_ (f == top_f_, ascending g) is never behind the later buckets: top_f_ was popped from
    // the current one. It goes before the current heap's entries of equal f.
    if (!top_.empty() && (current_.empty() || top_.back().f <= current_.front().f)) {
      const Entry e = top_.back();
      top_.pop_back();
      return e;
    }
    while (current_.empty()) {
      ++cur_;
      auto& next = buckets_[static_cast<std::size_t>(cur_) & mask_];
      if (next.empty()) continue;
      current_.swap(next);
      std::make_heap(current_.begin(), current_.end(), Later{});
    }
    std::pop_heap(current_.begin(), current_.end(), Later{});
    const Entry e = current_.back();
    current_.pop_back();
    if (e.f != top_f_) {
      // A new f. top_ is empty unless this f is smaller than its (only a weighted search
      // makes one): then top_ goes back into the heap.
      for (const Entry& t : top_) {
        current_.push_back(t);
        std::push_heap(current_.begin(), current_.end(), Later{});
      }
      top_.clear();
      top_f_ = e.f;
    }
    return e;
  }

 private:
  double inv_width_;
  std::vector<std::vector<Entry>> buckets_;
  std::size_t mask_ = 0;
  std::vector<Entry> current_;
  // The dive's stack: entries of f == top_f_ (the f last popped from current_), g ascending.
  std::vector<Entry> top_;
  double top_f_ = std::numeric_limits<double>::quiet_NaN();
  std::int64_t cur_ = 0;
  std::size_t size_ = 0;
};

}  // namespace

ShortestPathSearch::ShortestPathSearch(const Lattice& lattice)
    : lat_(lattice),
      counts_(lattice.size()),
      dirs_(lattice.size()),
      state_(lattice.size()),
      parent_move_(lattice.size()) {}

std::size_t ShortestPathSearch::memory_bytes() const {
  return counts_.resident_bytes() + dirs_.resident_bytes() + state_.resident_bytes() +
         parent_move_.resident_bytes();
}

GridPath ShortestPathSearch::run(std::uint32_t s, std::uint32_t g, QueueKind queue,
                                 std::size_t max_expansions, double w, bool canonical) {
  // The pruning needs (f, g) order and a consistent heuristic; the radix heap orders by f only.
  prune_ = canonical && w <= 1.0 && queue != QueueKind::Radix;
  // Only the bucket queue's dive can close a node before an equally short way in
  // is known: the binary heap pops smaller g first, and with w = 0 (Dijkstra) f is g.
  late_ways_in_ = prune_ && queue == QueueKind::Bucket && w > 0;
  if (queue == QueueKind::Bucket) {
    // Keys are in cells. Largest rise of f in one move: the move's length plus w times the
    // heuristic's change (at most the move's length), i.e. (1 + w) * sqrt(3).
    BucketQueue q(1.0 / 4096, (1 + std::max(w, 1.0)) * kSqrt3);
    return search(s, g, max_expansions, w, q);
  }
  if (queue == QueueKind::Radix) {
    RadixQueue q;
    return search(s, g, max_expansions, w, q);
  }
  BinaryQueue q;
  return search(s, g, max_expansions, w, q);
}

std::uint8_t ShortestPathSearch::begin_generation() {
  if (gen_ >= 127) {
    // Back to all-unvisited; the cost is the pages touched since the last wrap, which are
    // given back to the kernel (the other arrays too: memory stays bounded by 127 searches).
    state_.clear();
    counts_.clear();
    dirs_.clear();
    parent_move_.clear();
    gen_ = 0;
  }
  ++gen_;
  return static_cast<std::uint8_t>(2 * gen_);
}

// The A* loop over one queue kind. The relaxation of the successors stays written out in it,
// which makes it longer than 80 lines: it is the hot loop (bench_planning BM_AStar), and every
// helper it calls is inlined.
template <class Queue>
GridPath ShortestPathSearch::search(std::uint32_t s, std::uint32_t goal, std::size_t max_expansions,
                                    double w, Queue& q) {
  GridPath out;
  if (s >= lat_.size() || goal >= lat_.size() || !lat_.free(s) || !lat_.free(goal)) return out;
  const std::uint8_t open = begin_generation(), closed = open + 1;
  const MoveTable mt = make_move_table(lat_);
  const std::uint32_t nx = static_cast<std::uint32_t>(lat_.nx());
  const std::uint32_t ny = static_cast<std::uint32_t>(lat_.ny());
  const auto gc = lat_.coords(goal);
  MoveCounts* counts = counts_.data();
  std::uint32_t* dirs = dirs_.data();
  std::uint8_t* state = state_.data();
  std::uint8_t* parent = parent_move_.data();
  counts[s] = MoveCounts{0, 0, 0};
  dirs[s] = 0;  // no incoming move: all successors
  state[s] = open;
  {
    const auto sc = lat_.coords(s);
    q.push(octile_f(counts[s], gc.x() - sc.x(), gc.y() - sc.y(), gc.z() - sc.z(), w), 0.0, s);
  }
  while (!q.empty()) {
    const Entry e = q.pop();
    const std::uint32_t u = e.v;
    // A stale queue entry (the node was improved later), unless a re-expansion (below).
    if (state[u] == closed && !e.redo) continue;
    // The 26 neighbours lie in 9 rows (dy, dz) of the flat arrays, far apart in memory: start
    // loading those cache lines now rather than miss on each neighbour in turn.
    for (std::int64_t row : mt.row_offsets) {
      __builtin_prefetch(state + (std::int64_t(u) + row), 1);
      __builtin_prefetch(counts + (std::int64_t(u) + row), 1);
    }
    state[u] = closed;
    ++out.expanded;
    if (u == goal) {
      out.found = true;
      break;
    }
    if (out.expanded >= max_expansions) {
      out.limit_hit = true;
      break;
    }
    const MoveCounts nu = counts[u];
    const int ux = static_cast<int>(u % nx), uy = static_cast<int>(u / nx % ny);
    const int uz = static_cast<int>(u / nx / ny);
    const int gx = gc.x() - ux, gy = gc.y() - uy, gz = gc.z() - uz;
    std::uint32_t mask = lat_.move_mask(ux, uy, uz);
    if (e.redo) {
      // Near obstacles the first expansion generated every successor already.
      if (mask != kAllMoves) continue;
      mask = e.redo;
    } else if (prune_ && mask == kAllMoves && dirs[u] != 0) {
      mask = canonical_successors(dirs[u], mt);
      dirs[u] |= kPrunedBit;
    }
    // Relax each successor v = u + move m; equal move counts record another optimal way in.
    // Straight moves first, then face and cube diagonals: pushes in ascending g.
    for (std::size_t kind = 0; kind < 3; ++kind)
      for (std::uint32_t todo = mask & mt.of_kind[kind]; todo; todo &= todo - 1) {
        const int m = std::countr_zero(todo);
        ++out.generated;  // (not std::popcount: baseline x86-64 makes that a libgcc call)
        const std::uint32_t v = static_cast<std::uint32_t>(std::int64_t(u) + mt.off[m]);
        const std::uint8_t sv = state[v];
        if (sv == closed && !late_ways_in_) continue;
        MoveCounts nv = nu;
        ++nv[kind];
        if (sv == closed) {
          // The bucket queue's dive pops deeper nodes first among equal f, so v may have been
          // expanded before this equally short way in was known. The pruning needs every optimal
          // way in: queue a re-expansion of v for the canonical successors that move m adds.
          // (counts first: its row is prefetched, and it rules out almost every closed v.)
          if (same_counts(nv, counts[v]) && (dirs[v] & kPrunedBit) && !(dirs[v] & (1u << m))) {
            const std::uint32_t added =
                mt.within[m] & ~canonical_successors(dirs[v] & kAllMoves, mt);
            dirs[v] |= 1u << m;
            if (added)
              q.push(octile_f(nv, gx - mt.dx[m], gy - mt.dy[m], gz - mt.dz[m], w),
                     path_cells(nv[0], nv[1], nv[2]), v, added);
          }
          continue;
        }
        const double ng = path_cells(nv[0], nv[1], nv[2]);
        if (sv == open) {
          if (same_counts(nv, counts[v])) {  // an equally short way in (exact: same move counts)
            dirs[v] |= 1u << m;
            continue;
          }
          if (ng >= path_cells(counts[v][0], counts[v][1], counts[v][2])) continue;
        }
        counts[v] = nv;
        dirs[v] = 1u << m;
        state[v] = open;
        parent[v] = static_cast<std::uint8_t>(m);
        q.push(octile_f(nv, gx - mt.dx[m], gy - mt.dy[m], gz - mt.dz[m], w), ng, v);
      }
  }
  if (out.found) {
    const MoveCounts& n = counts[goal];
    out.cost_m = path_cells(n[0], n[1], n[2]) * lat_.resolution();
    out.nodes = trace_back(s, goal, parent, mt);
  }
  return out;
}

std::vector<std::uint32_t> smooth_path(const Lattice& lattice,
                                       const std::vector<std::uint32_t>& nodes) {
  if (nodes.size() <= 2) return nodes;
  std::vector<std::uint32_t> out{nodes.front()};
  std::size_t i = 0;
  while (i + 1 < nodes.size()) {
    std::size_t best = i + 1;
    for (std::size_t j = nodes.size() - 1; j > i + 1; --j)
      if (lattice.line_of_sight(nodes[i], nodes[j])) {
        best = j;
        break;
      }
    out.push_back(nodes[best]);
    i = best;
  }
  return out;
}

}  // namespace helio::planning
