// Shortest paths on the lattice: A* (Hart, Nilsson & Raphael 1968) with the admissible and
// consistent 3D octile heuristic, and line-of-sight path smoothing.
#pragma once

#include "helio/planning/lattice.hpp"

#include <cstdint>
#include <vector>

namespace helio::planning {

/// Priority queue used by A*.
enum class QueueKind {
  Bucket,      ///< Buckets of f (width 1/16 cell), the current one a small heap: exact order.
  Radix,       ///< Monotone radix heap on the bits of f.
  BinaryHeap,  ///< std::priority_queue (the baseline).
};

/// Result of a lattice search.
struct GridPath {
  bool found = false;
  bool limit_hit = false;             ///< Stopped by max_expansions.
  std::vector<std::uint32_t> nodes;   ///< Start to goal, inclusive.
  double cost_m = 0;                  ///< Sum of move lengths, metres.
  std::size_t expanded = 0;           ///< Nodes closed.
};

/// Reusable A* workspace over one lattice (arrays sized once; a generation counter avoids
/// clearing them between searches). Not thread-safe; use one per thread.
class ShortestPathSearch {
 public:
  explicit ShortestPathSearch(const Lattice& lattice);

  /// A* from s to g (both must be free, else not found). heuristic_weight = 0 gives Dijkstra.
  GridPath run(std::uint32_t s, std::uint32_t g, QueueKind queue = QueueKind::Bucket,
               std::size_t max_expansions = SIZE_MAX, double heuristic_weight = 1.0);

 private:
  template <class Queue>
  GridPath search(std::uint32_t s, std::uint32_t g, std::size_t max_expansions, double w,
                  Queue& queue);

  struct NodeState {
    double g;
    std::uint32_t stamp;   // == gen_: g valid (open); == gen_ + 1: closed
    std::uint32_t parent;
  };
  const Lattice& lat_;
  std::vector<NodeState> st_;
  std::uint32_t gen_ = 0;
};

/// Greedy line-of-sight shortcutting of a lattice path (path smoothing as in Botea, Mueller &
/// Schaeffer 2004, "Near optimal hierarchical path-finding"; the any-angle idea of Theta*,
/// Nash et al. 2007): from each kept node, jump to the farthest later node in line of sight
/// (Lattice::line_of_sight, a 3D supercover walk). Returns the kept nodes.
std::vector<std::uint32_t> smooth_path(const Lattice& lattice,
                                       const std::vector<std::uint32_t>& nodes);

}  // namespace helio::planning
