#include "helio/planning/astar.hpp"

#include "helio/planning/radix_heap.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <functional>
#include <limits>
#include <queue>

namespace helio::planning {
namespace {

class BinaryQueue {
 public:
  bool empty() const { return q_.empty(); }
  void push(double f, std::uint32_t v) { q_.emplace(f, v); }
  std::pair<double, std::uint32_t> pop() {
    auto e = q_.top();
    q_.pop();
    return e;
  }

 private:
  std::priority_queue<std::pair<double, std::uint32_t>, std::vector<std::pair<double, std::uint32_t>>,
                      std::greater<>>
      q_;
};

class RadixQueue {
 public:
  bool empty() const { return h_.empty(); }
  void push(double f, std::uint32_t v) {
    // A consistent heuristic makes f monotone up to rounding; clamp ulp-level violations.
    std::uint64_t k = monotone_key(f);
    if (k < h_.last()) k = h_.last();
    h_.push(k, v);
  }
  std::pair<double, std::uint32_t> pop() {
    auto e = h_.pop();
    return {0.0, e.second};
  }

 private:
  RadixHeap<std::uint32_t> h_;
};

/// Bucket queue over f for a monotone search: bucket b holds keys in [b*width, (b+1)*width), a
/// circular array of them covers the largest step f can take in one relaxation, and the bucket
/// being popped is a binary heap, so the order is exact (equal to a heap's) while pushes into
/// later buckets are appends. f never decreases by more than rounding for a consistent
/// heuristic with weight <= 1; smaller keys are clamped to the current bucket (as the radix
/// heap does), which only a weighted search (w > 1, not exact anyway) can cause.
class BucketQueue {
 public:
  BucketQueue(double width, double max_step) : inv_width_(1.0 / width) {
    const auto n = static_cast<std::size_t>(std::ceil(max_step * inv_width_)) + 2;
    buckets_.resize(std::bit_ceil(n));
    mask_ = buckets_.size() - 1;
  }
  bool empty() const { return size_ == 0; }
  void push(double f, std::uint32_t v) {
    std::int64_t b = static_cast<std::int64_t>(f * inv_width_);
    if (size_ == 0 && current_.empty()) cur_ = b;  // first push, or restart after draining
    if (b <= cur_) {
      current_.emplace_back(f, v);
      std::push_heap(current_.begin(), current_.end(), std::greater<>{});
    } else {
      buckets_[static_cast<std::size_t>(b) & mask_].emplace_back(f, v);
    }
    ++size_;
  }
  std::pair<double, std::uint32_t> pop() {
    while (current_.empty()) {
      ++cur_;
      auto& next = buckets_[static_cast<std::size_t>(cur_) & mask_];
      if (next.empty()) continue;
      current_.swap(next);
      std::make_heap(current_.begin(), current_.end(), std::greater<>{});
    }
    std::pop_heap(current_.begin(), current_.end(), std::greater<>{});
    auto e = current_.back();
    current_.pop_back();
    --size_;
    return e;
  }

 private:
  double inv_width_;
  std::vector<std::vector<std::pair<double, std::uint32_t>>> buckets_;
  std::size_t mask_ = 0;
  std::vector<std::pair<double, std::uint32_t>> current_;
  std::int64_t cur_ = 0;
  std::size_t size_ = 0;
};

}  // namespace

ShortestPathSearch::ShortestPathSearch(const Lattice& lattice)
    : lat_(lattice), st_(lattice.size(), NodeState{0, 0, 0}) {}

GridPath ShortestPathSearch::run(std::uint32_t s, std::uint32_t g, QueueKind queue,
                                 std::size_t max_expansions, double w) {
  if (queue == QueueKind::Bucket) {
    // Largest rise of f in one move: the move's length plus w times the heuristic's change
    // (at most the move's length, in cells times r), i.e. (1 + w) * sqrt(3) * r.
    const double r = lat_.resolution();
    BucketQueue q(r / 16, (1 + std::max(w, 1.0)) * std::sqrt(3.0) * r);
    return search(s, g, max_expansions, w, q);
  }
  if (queue == QueueKind::Radix) {
    RadixQueue q;
    return search(s, g, max_expansions, w, q);
  }
  BinaryQueue q;
  return search(s, g, max_expansions, w, q);
}

template <class Queue>
GridPath ShortestPathSearch::search(std::uint32_t s, std::uint32_t goal,
                                    std::size_t max_expansions, double w, Queue& q) {
  GridPath out;
  if (s >= lat_.size() || goal >= lat_.size() || !lat_.free(s) || !lat_.free(goal)) return out;
  if (gen_ >= std::numeric_limits<std::uint32_t>::max() - 3) {
    for (auto& n : st_) n.stamp = 0;
    gen_ = 0;
  }
  gen_ += 2;
  const std::uint32_t open = gen_, closed = gen_ + 1;
  const double r = lat_.resolution();
  const double hw = w * r;
  const int nx = lat_.nx(), ny = lat_.ny();
  const auto gc = lat_.coords(goal);
  std::array<double, 26> len{};
  std::array<std::int64_t, 26> off{};
  std::array<int, 26> mdx{}, mdy{}, mdz{};
  for (int m = 0; m < 26; ++m) {
    len[m] = lat_.move_length_m(m);
    off[m] = lat_.offset(m);
    mdx[m] = lattice_moves()[m].dx;
    mdy[m] = lattice_moves()[m].dy;
    mdz[m] = lattice_moves()[m].dz;
  }
  std::array<std::int64_t, 9> row_offsets{};
  for (int dz = -1, i = 0; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy) row_offsets[i++] = (std::int64_t(dz) * ny + dy) * nx;
  st_[s] = NodeState{0.0, open, s};
  q.push(hw * octile_cells(gc.x() - lat_.coords(s).x(), gc.y() - lat_.coords(s).y(),
                           gc.z() - lat_.coords(s).z()),
         s);
  NodeState* st = st_.data();
  while (!q.empty()) {
    const std::uint32_t u = q.pop().second;
    NodeState& su = st[u];
    if (su.stamp == closed) continue;
    // The 26 neighbours lie in 9 rows (dy, dz) of the flat array, far apart in memory: start
    // loading those cache lines now rather than miss on each neighbour in turn.
    for (std::int64_t row : row_offsets) __builtin_prefetch(st + (std::int64_t(u) + row), 1);
    su.stamp = closed;
    ++out.expanded;
    if (u == goal) {
      out.found = true;
      break;
    }
    if (out.expanded >= max_expansions) {
      out.limit_hit = true;
      break;
    }
    const double gu = su.g;
    const int ui = static_cast<int>(u % static_cast<std::uint32_t>(nx));
    const std::uint32_t rest = u / static_cast<std::uint32_t>(nx);
    const int uj = static_cast<int>(rest % static_cast<std::uint32_t>(ny));
    const int uk = static_cast<int>(rest / static_cast<std::uint32_t>(ny));
    const int gx = gc.x() - ui, gy = gc.y() - uj, gz = gc.z() - uk;
    std::uint32_t mask = lat_.move_mask(u);
    while (mask) {
      const int m = std::countr_zero(mask);
      mask &= mask - 1;
      const std::uint32_t v = static_cast<std::uint32_t>(std::int64_t(u) + off[m]);
      NodeState& sv = st[v];
      if (sv.stamp == closed) continue;
      const double ng = gu + len[m];
      if (sv.stamp == open && ng >= sv.g) continue;
      sv.g = ng;
      sv.stamp = open;
      sv.parent = u;
      q.push(ng + hw * octile_cells(gx - mdx[m], gy - mdy[m], gz - mdz[m]), v);
    }
  }
  if (out.found) {
    out.cost_m = st[goal].g;
    for (std::uint32_t v = goal;; v = st[v].parent) {
      out.nodes.push_back(v);
      if (v == s) break;
    }
    std::reverse(out.nodes.begin(), out.nodes.end());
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
