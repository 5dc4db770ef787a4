// Jump Point Search (Harabor & Grastien 2011, "Online Graph Pruning for Pathfinding on Grid
// Maps", AAAI; in 3D as in Liu et al. 2017, RA-L, jps3d) over the lattice's 26-connected,
// no-corner-cutting moves (Lattice::move_mask). Exact: the same shortest lengths as A* on the
// same graph. The pruning and forced-neighbour rule and its proof: docs/planning.md, "Jump
// Point Search".
#pragma once

#include "helio/planning/astar.hpp"
#include "helio/planning/lattice.hpp"

#include <array>
#include <cstdint>
#include <vector>

namespace helio::planning {

/// The lattice-independent tables of the pruning rule, move indices as lattice_moves().
struct JpsRules {
  /// within[d]: the moves whose non-zero components are a subset of d's with d's signs (d
  /// included): the natural successors after arriving by d.
  std::array<std::uint32_t, 26> within{};
  /// corners[d][b]: for a node x reached by d (from p = x - d) and a move b to n = x + b, the
  /// moves from x to the corners of the smallest box holding p, x and n. All of them allowed
  /// means that box is free (every move's bounding box is), and then the step p -> x -> n is
  /// never needed: a path from p to n inside the box is shorter, or as long with its more
  /// diagonal move first (docs/planning.md). Otherwise a b not within d is forced.
  std::array<std::array<std::uint32_t, 26>, 26> corners{};
  static const JpsRules& get();
};

/// The moves a node with allowed moves `allowed` (Lattice::move_mask) must generate after
/// arriving by move d: the natural ones (within d) and the forced ones, all allowed.
std::uint32_t jps_successors(const JpsRules& r, int d, std::uint32_t allowed);

/// JPS over one lattice, with f-bounded jumps. Per query it touches the jump points it stores
/// (a hash table cleared by the slots used) and the nodes its jumps scan: nothing scales with
/// the lattice's size. Reusable across queries; not thread-safe (one per thread).
///
/// Jumps in 3D scan whole octants (each diagonal step starts face-diagonal and straight
/// sub-jumps), far more nodes than A* expands. Two changes keep the scan near A*'s region and
/// stay exact (docs/planning.md): a jump also stops at the first node whose f = g + h exceeds
/// f of the expanded jump point plus `f_slack_cells` (that node becomes a jump point, so its
/// continuation is only scanned once the queue reaches its f), and a node found by a sub-jump
/// is pushed directly (its turning point kept as a path record only) instead of making the
/// turning point a jump point. The search ends as soon as a jump reaches the goal with g equal
/// to f of the jump point being expanded (no path can be shorter: f never decreases).
class JumpPointSearch {
 public:
  explicit JumpPointSearch(const Lattice& lattice, double f_slack_cells = 0.0);

  /// Shortest path from s to g (both must be free, else not found). GridPath::nodes is the
  /// full lattice walk (every node of every jump); expanded counts jump points expanded,
  /// generated the nodes jumps scanned. max_expansions bounds the jump points expanded.
  GridPath run(std::uint32_t s, std::uint32_t g, std::size_t max_expansions = SIZE_MAX);

  const Lattice& lattice() const { return lat_; }
  /// Jump points pushed in the last run.
  std::size_t pushed() const { return pushed_; }

 private:
  using MoveCounts = std::array<std::uint32_t, 3>;
  struct Slot {
    std::uint32_t key = UINT32_MAX;  // node, UINT32_MAX: empty
    std::uint32_t rec = 0;           // path record of its best arrival
    MoveCounts g{};                  // straight, face- and cube-diagonal moves from s
    std::uint32_t dirs = 0;          // bit m: arrived optimally by a jump along move m
    bool closed = false;
  };
  /// Path tree: node reached from the parent record's node by a straight run of `move`.
  struct Record {
    std::uint32_t node, parent;
    std::uint8_t move;
  };
  /// Where a jump starts: a jump point (rec set) or a turning point on a jump (record made
  /// when something found beyond it is pushed).
  struct Origin {
    std::uint32_t node;
    const Origin* from;
    std::uint8_t move;
    mutable std::uint32_t rec;
  };
  Slot& slot(std::uint32_t v);
  void clear_table();
  std::uint32_t record(const Origin& o);
  std::uint32_t successors(int x, int y, int z, std::uint32_t dirs, bool start);
  void jump(int x, int y, int z, int d, MoveCounts g, const Origin& from);
  void push(std::uint32_t v, const MoveCounts& g, int d, const Origin& from, int x, int y, int z);
  bool forced_or_goal(int x, int y, int z, int d, std::uint32_t& mask);

  const Lattice& lat_;
  const JpsRules& rules_;
  double slack_;
  std::array<std::int64_t, 26> off_{};
  std::vector<Slot> table_;
  std::vector<std::uint32_t> used_;  // slots written this query
  std::vector<Record> records_;
  struct Entry {
    double f, g;
    std::uint32_t v;
  };
  std::vector<Entry> heap_;
  std::size_t filled_ = 0;
  int gx_ = 0, gy_ = 0, gz_ = 0;
  double f_bound_ = 0, f_min_ = 0;
  bool done_ = false;  // the goal was pushed with g = f of the expanded jump point: optimal
  std::size_t scanned_ = 0, pushed_ = 0;
};

}  // namespace helio::planning
