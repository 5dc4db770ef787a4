// Shortest paths on the lattice: A* (Hart, Nilsson & Raphael 1968) with the admissible and
// consistent 3D octile heuristic, and line-of-sight path smoothing.
#pragma once

#include "helio/planning/lattice.hpp"
#include "helio/planning/paged_array.hpp"

#include <array>
#include <cstdint>
#include <vector>

namespace helio::planning {

/// Priority queue used by A*.
enum class QueueKind {
  Bucket,      ///< Buckets of f (width 1/4096 cell), the current one a heap: exact (f, g) order.
  Radix,       ///< Monotone radix heap on the bits of f (order on f only: no pruning).
  BinaryHeap,  ///< std::priority_queue on (f, g) (the baseline).
};

/// Result of a lattice search.
struct GridPath {
  bool found = false;
  bool limit_hit = false;            ///< Stopped by max_expansions.
  std::vector<std::uint32_t> nodes;  ///< Start to goal, inclusive.
  double cost_m = 0;                 ///< Sum of move lengths, metres.
  std::size_t expanded = 0;          ///< Nodes closed.
  std::size_t generated = 0;         ///< Successor moves examined (after pruning).
};

/// Reusable A* workspace over one lattice. Its per-node arrays (18 bytes per node) are
/// anonymous mappings (ZeroPagedArray): constructing one costs O(1) whatever the lattice's
/// size, memory grows with the pages searches touch, and a generation counter in the state
/// byte makes every earlier mark "unvisited" without clearing, except once every 127 searches
/// (then the touched pages are given back). So a search costs the nodes it touches. Keep one
/// per lattice and reuse it (PlanWorkspace does). Not thread-safe; use one per thread.
///
/// Canonical pruning (the diagonal-first canonical ordering of Sturtevant & Rabin 2016,
/// "Canonical Orderings on Grids", IJCAI, taken to 26-connected 3D): at a node whose 26
/// neighbours are all free, a successor move is generated only if it lies "within" one of the
/// node's optimal incoming moves (its non-zero components a subset of that move's, same signs).
/// Any other two-move step p -> u -> n inside the free cube is either longer than a path from
/// p to n through the cube or equally long with a more diagonal first move, and repeatedly
/// putting the more diagonal move first ends in a path of the same length that the pruned
/// search generates. Near obstacles every successor is generated. That argument needs every
/// optimal incoming move of a node to have its canonical successors generated: equal lengths
/// are detected exactly (move counts), and since the bucket queue dives among equal f (below),
/// a node may be expanded before an equally short way in is found; that way in then queues a
/// re-expansion of the node for the successors it adds. Tested against Dijkstra without
/// pruning.
///
/// Tie order: the bucket queue dives. Among equal f, the successors just pushed at the f being
/// expanded are popped deepest first (a stack), before the older entries of that f, which come
/// smaller g first. Under the octile heuristic every node of the region of optimal paths
/// between two points in open space has the same f and the goal is its deepest node, so a
/// smaller-g-first order expands that whole region before the goal; the dive follows one
/// optimal path (bench_bigmap: 3x fewer expansions on the city-like map). The binary heap keeps
/// the (f, smaller g) order of the textbook baseline.
class ShortestPathSearch {
 public:
  explicit ShortestPathSearch(const Lattice& lattice);

  /// A* from s to g (both must be free, else not found). heuristic_weight = 0 gives Dijkstra.
  /// `canonical` prunes successors in open space to the canonical ones (below); it applies
  /// when heuristic_weight <= 1 and the queue is Bucket or BinaryHeap, and keeps the cost exact.
  GridPath run(std::uint32_t s, std::uint32_t g, QueueKind queue = QueueKind::Bucket,
               std::size_t max_expansions = SIZE_MAX, double heuristic_weight = 1.0,
               bool canonical = true);

  const Lattice& lattice() const { return lat_; }
  /// Bytes of the search arrays backed by memory now (resident pages).
  std::size_t memory_bytes() const;

 private:
  /// Starts a new search: marks of earlier searches become "unvisited"; returns the open mark.
  std::uint8_t begin_generation();
  template <class Queue>
  GridPath search(std::uint32_t s, std::uint32_t g, std::size_t max_expansions, double w,
                  Queue& queue);

  // Structure of arrays: the hot test for each of a node's 26 neighbours ("closed?") reads one
  // byte, so the state of a whole neighbourhood stays in cache; g is read only for open nodes.
  // g is kept as move counts (straight, face-diagonal, cube-diagonal): 1, sqrt 2 and sqrt 3
  // are linearly independent over the rationals, so two paths are equally long exactly when
  // their counts are equal, and the ties the canonical pruning depends on are exact.
  using MoveCounts = std::array<std::uint32_t, 3>;
  const Lattice& lat_;
  ZeroPagedArray<MoveCounts> counts_;         // g (valid when open or closed)
  ZeroPagedArray<std::uint32_t> dirs_;        // bit m: move m is an optimal way in
  ZeroPagedArray<std::uint8_t> state_;        // 2*gen_: open, 2*gen_+1: closed, else unvisited
  ZeroPagedArray<std::uint8_t> parent_move_;  // one optimal way in, for the path
  std::uint8_t gen_ = 0;                      // in [1, 127]; wraps with one clear of state_
  bool prune_ = false;
  bool late_ways_in_ = false;  // a closed node may still get an equally short way in (run())
};

/// Greedy line-of-sight shortcutting of a lattice path (path smoothing as in Botea, Mueller &
/// Schaeffer 2004, "Near optimal hierarchical path-finding"; the any-angle idea of Theta*,
/// Nash et al. 2007): from each kept node, jump to the farthest later node in line of sight
/// (Lattice::line_of_sight, a 3D supercover walk). Returns the kept nodes.
std::vector<std::uint32_t> smooth_path(const Lattice& lattice,
                                       const std::vector<std::uint32_t>& nodes);

}  // namespace helio::planning
