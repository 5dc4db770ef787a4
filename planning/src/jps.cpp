#include "helio/planning/jps.hpp"

#include <algorithm>
#include <bit>
#include <cstdlib>

namespace helio::planning {
namespace {

constexpr double kSqrt2 = 1.4142135623730951, kSqrt3 = 1.7320508075688772;
constexpr std::uint32_t kAllMoves = (1u << 26) - 1;
constexpr std::uint32_t kNone = UINT32_MAX;

/// Length in cells of n[0] straight, n[1] face- and n[2] cube-diagonal moves, always summed in
/// this order: equal counts give bit-identical doubles, so ties in f and g are exact (as in
/// astar.cpp; 1, sqrt 2 and sqrt 3 are linearly independent over the rationals).
inline double path_cells(std::uint32_t n0, std::uint32_t n1, std::uint32_t n2) {
  return double(n0) + double(n1) * kSqrt2 + double(n2) * kSqrt3;
}

/// Bit of the 3x3x3 neighbourhood for an offset in -1..1.
constexpr int nb_bit(int dx, int dy, int dz) { return (dz + 1) * 9 + (dy + 1) * 3 + dx + 1; }

int kind(const Move& m) { return std::abs(m.dx) + std::abs(m.dy) + std::abs(m.dz) - 1; }

/// f = g + octile h, both as move counts summed once (exact ties, see path_cells()).
double octile_f(const std::array<std::uint32_t, 3>& n, int dx, int dy, int dz) {
  int a = std::abs(dx), b = std::abs(dy), c = std::abs(dz);
  if (a < b) std::swap(a, b);
  if (b < c) std::swap(b, c);
  if (a < b) std::swap(a, b);
  return path_cells(n[0] + std::uint32_t(a - b), n[1] + std::uint32_t(b - c),
                    n[2] + std::uint32_t(c));
}

/// (f, then g) ascending: among equal f the smaller g first, so every optimal predecessor of a
/// jump point is expanded before it and its set of optimal arrival moves is complete.
struct Later {
  template <class Entry>
  bool operator()(const Entry& a, const Entry& b) const {
    return a.f > b.f || (a.f == b.f && a.g > b.g);
  }
};

}  // namespace

/// Index in lattice_moves() of the move (dx, dy, dz), not all zero.
int move_index(int dx, int dy, int dz) {
  const int b = nb_bit(dx, dy, dz);
  return b < 13 ? b : b - 1;  // lattice_moves() skips the centre
}

const JpsRules& JpsRules::get() {
  static const JpsRules rules = [] {
    JpsRules r;
    const auto& mv = lattice_moves();
    for (int d = 0; d < 26; ++d)
      for (int b = 0; b < 26; ++b) {
        const Move &a = mv[std::size_t(d)], &e = mv[std::size_t(b)];
        if ((e.dx == 0 || e.dx == a.dx) && (e.dy == 0 || e.dy == a.dy) &&
            (e.dz == 0 || e.dz == a.dz))
          r.within[std::size_t(d)] |= 1u << b;
        // Per axis the box of p = -a, 0 and n = e spans [lo, hi]; its corners as moves from 0.
        const int p[3] = {-a.dx, -a.dy, -a.dz}, n[3] = {e.dx, e.dy, e.dz};
        int choice[3][2], count[3];
        for (int k = 0; k < 3; ++k) {
          const int lo = std::min({p[k], n[k], 0}), hi = std::max({p[k], n[k], 0});
          count[k] = 0;
          if (lo < 0) choice[k][count[k]++] = lo;
          if (hi > 0) choice[k][count[k]++] = hi;
          if (count[k] == 0) choice[k][count[k]++] = 0;
        }
        std::uint32_t bits = 0;
        for (int i = 0; i < count[0]; ++i)
          for (int j = 0; j < count[1]; ++j)
            for (int k = 0; k < count[2]; ++k)
              if (choice[0][i] || choice[1][j] || choice[2][k])
                bits |= 1u << move_index(choice[0][i], choice[1][j], choice[2][k]);
        r.corners[std::size_t(d)][std::size_t(b)] = bits;
      }
    return r;
  }();
  return rules;
}

std::uint32_t jps_successors(const JpsRules& r, int d, std::uint32_t allowed) {
  const std::uint32_t natural = r.within[std::size_t(d)] & allowed;
  std::uint32_t forced = 0;
  for (std::uint32_t rest = allowed & ~r.within[std::size_t(d)]; rest; rest &= rest - 1) {
    const int b = std::countr_zero(rest);
    const std::uint32_t c = r.corners[std::size_t(d)][std::size_t(b)];
    if ((allowed & c) != c) forced |= 1u << b;
  }
  return natural | forced;
}

JumpPointSearch::JumpPointSearch(const Lattice& lattice, double f_slack_cells)
    : lat_(lattice), rules_(JpsRules::get()), slack_(f_slack_cells), table_(1u << 12) {
  for (int m = 0; m < 26; ++m) off_[std::size_t(m)] = lattice.offset(m);
}

JumpPointSearch::Slot& JumpPointSearch::slot(std::uint32_t v) {
  if (2 * (filled_ + 1) > table_.size()) {  // grow: rehash the used slots
    std::vector<Slot> old;
    old.swap(table_);
    table_.assign(2 * old.size(), Slot{});
    const std::vector<std::uint32_t> was = std::move(used_);
    used_.clear();
    filled_ = 0;
    for (std::uint32_t i : was) slot(old[i].key) = old[i];
  }
  const std::size_t mask = table_.size() - 1;
  // Fibonacci hashing: the top bits of v times 2^64 / golden ratio.
  const int shift = 64 - std::countr_zero(table_.size());
  for (std::size_t i = std::size_t((std::uint64_t(v) * 0x9E3779B97F4A7C15ull) >> shift);;
       i = (i + 1) & mask) {
    if (table_[i].key == v) return table_[i];
    if (table_[i].key == kNone) {
      table_[i] = Slot{};
      table_[i].key = v;
      used_.push_back(std::uint32_t(i));
      ++filled_;
      return table_[i];
    }
  }
}

void JumpPointSearch::clear_table() {
  for (std::uint32_t i : used_) table_[i] = Slot{};
  used_.clear();
  filled_ = 0;
}

// True when (x, y, z), reached by move d, is the goal or has a forced successor; mask gets its
// allowed moves. Open nodes (all 26 moves allowed) never have forced successors.
bool JumpPointSearch::forced_or_goal(int x, int y, int z, int d, std::uint32_t& mask) {
  mask = lat_.move_mask(x, y, z);
  if (x == gx_ && y == gy_ && z == gz_) return true;
  if (mask == kAllMoves) return false;
  return (jps_successors(rules_, d, mask) & ~rules_.within[std::size_t(d)]) != 0;
}

std::uint32_t JumpPointSearch::record(const Origin& o) {
  if (o.rec == kNone) {
    const std::uint32_t parent = record(*o.from);
    o.rec = std::uint32_t(records_.size());
    records_.push_back({o.node, parent, o.move});
  }
  return o.rec;
}

// v (at x, y, z) reached from `from` by a straight run of move d with g: a jump point.
void JumpPointSearch::push(std::uint32_t v, const MoveCounts& g, int d, const Origin& from, int x,
                           int y, int z) {
  Slot& sv = slot(v);
  const double ng = path_cells(g[0], g[1], g[2]);
  if (sv.dirs != 0 || sv.closed) {  // seen before (the start is closed first)
    if (sv.closed) return;
    if (g == sv.g) {  // an equally short arrival (exact: same move counts)
      sv.dirs |= 1u << d;
      return;
    }
    if (ng >= path_cells(sv.g[0], sv.g[1], sv.g[2])) return;
  }
  sv.g = g;
  sv.dirs = 1u << d;
  const std::uint32_t parent = record(from);  // records only: sv stays valid
  sv.rec = std::uint32_t(records_.size());
  records_.push_back({v, parent, std::uint8_t(d)});
  // f of the expanded jump point is the least f of any open path, so g = that f is optimal.
  if (x == gx_ && y == gy_ && z == gz_ && ng == f_min_) done_ = true;
  heap_.push_back({octile_f(g, gx_ - x, gy_ - y, gz_ - z), ng, v});
  std::push_heap(heap_.begin(), heap_.end(), Later{});
  ++pushed_;
}

// Jump from (x, y, z) along move d (allowed there), g the moves to (x, y, z). A node that is
// the goal, has a forced successor or lies beyond the f bound is pushed and ends the jump; at
// the other nodes of a diagonal jump, the jumps along its natural non-parallel successors are
// made in place (what they find is pushed with this node as a path record).
void JumpPointSearch::jump(int x, int y, int z, int d, MoveCounts g, const Origin& from) {
  const Move& mv = lattice_moves()[std::size_t(d)];
  const std::size_t kd = std::size_t(kind(mv));
  const std::uint32_t sub = rules_.within[std::size_t(d)] & ~(1u << d);
  std::uint32_t v = lat_.index(x, y, z);
  for (;;) {
    x += mv.dx;
    y += mv.dy;
    z += mv.dz;
    v = std::uint32_t(std::int64_t(v) + off_[std::size_t(d)]);
    ++g[kd];
    ++scanned_;
    std::uint32_t mask;
    if (forced_or_goal(x, y, z, d, mask) || octile_f(g, gx_ - x, gy_ - y, gz_ - z) > f_bound_) {
      push(v, g, d, from, x, y, z);
      return;
    }
    if ((sub & mask) && !done_) {
      const Origin here{v, &from, std::uint8_t(d), kNone};
      for (std::uint32_t s = sub & mask; s && !done_; s &= s - 1)
        jump(x, y, z, std::countr_zero(s), g, here);
    }
    if (done_ || !((mask >> d) & 1u)) return;
  }
}

// The moves to jump along from a jump point: every allowed move from the start, else the
// natural and forced successors of each optimal arrival move.
std::uint32_t JumpPointSearch::successors(int x, int y, int z, std::uint32_t dirs, bool start) {
  const std::uint32_t mask = lat_.move_mask(x, y, z);
  if (start) return mask;
  std::uint32_t out = 0;
  if (mask == kAllMoves) {
    for (; dirs; dirs &= dirs - 1) out |= rules_.within[std::size_t(std::countr_zero(dirs))];
    return out;
  }
  for (; dirs; dirs &= dirs - 1) out |= jps_successors(rules_, std::countr_zero(dirs), mask);
  return out;
}

GridPath JumpPointSearch::run(std::uint32_t s, std::uint32_t goal, std::size_t max_expansions) {
  GridPath out;
  clear_table();
  records_.clear();
  heap_.clear();
  scanned_ = pushed_ = 0;
  done_ = false;
  if (s >= lat_.size() || goal >= lat_.size() || !lat_.free(s) || !lat_.free(goal)) return out;
  const auto gc = lat_.coords(goal);
  gx_ = gc.x(), gy_ = gc.y(), gz_ = gc.z();
  {
    const auto sc = lat_.coords(s);
    slot(s).rec = 0;  // g = 0, no arrival move
    records_.push_back({s, kNone, 0});
    heap_.push_back({octile_f({0, 0, 0}, gx_ - sc.x(), gy_ - sc.y(), gz_ - sc.z()), 0.0, s});
  }
  while (!heap_.empty()) {
    std::pop_heap(heap_.begin(), heap_.end(), Later{});
    const Entry top = heap_.back();
    heap_.pop_back();
    Slot& su = slot(top.v);
    if (su.closed) continue;  // stale entry
    su.closed = true;
    ++out.expanded;
    if (top.v == goal) {
      out.found = true;
      break;
    }
    if (out.expanded >= max_expansions) {
      out.limit_hit = true;
      break;
    }
    // Copies: the table may grow (and move su) while the jumps push.
    const MoveCounts gu = su.g;
    const Origin here{top.v, nullptr, 0, su.rec};
    f_min_ = top.f;
    f_bound_ = top.f + slack_;
    const auto uc = lat_.coords(top.v);
    for (std::uint32_t m = successors(uc.x(), uc.y(), uc.z(), su.dirs, top.v == s); m && !done_;
         m &= m - 1)
      jump(uc.x(), uc.y(), uc.z(), std::countr_zero(m), gu, here);
    if (done_) {
      out.found = true;
      break;
    }
  }
  out.generated = scanned_;
  if (!out.found) return out;
  const MoveCounts& n = slot(goal).g;
  out.cost_m = path_cells(n[0], n[1], n[2]) * lat_.resolution();
  // The walk: each record is a straight run of its move from its parent record's node.
  for (std::uint32_t r = slot(goal).rec; r != 0;) {
    const Record& rec = records_[r];
    const std::uint32_t from = records_[rec.parent].node;
    for (std::uint32_t w = rec.node; w != from; w = std::uint32_t(std::int64_t(w) - off_[rec.move]))
      out.nodes.push_back(w);
    r = rec.parent;
  }
  out.nodes.push_back(s);
  std::reverse(out.nodes.begin(), out.nodes.end());
  return out;
}

}  // namespace helio::planning
