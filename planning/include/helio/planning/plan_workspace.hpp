// Search state reused across plan() calls on one lattice, so that a batch of queries on a big
// map costs the nodes each query touches, not the map.
#pragma once

#include "helio/planning/astar.hpp"
#include "helio/planning/lattice.hpp"

#include <cstdint>
#include <memory>

namespace helio::planning {

/// Holds the A* workspace (ShortestPathSearch) of the last lattice it was used with. The
/// lattice planners (astar, astar_heap, dijkstra, smoothed_astar) and the connectivity check
/// of the other lattice planners use it when plan() is given one. A different lattice (told
/// by address and Lattice::uid) replaces the state. The lattice must outlive its use here.
/// Not thread-safe: one per thread.
class PlanWorkspace {
 public:
  /// The search over `lattice`, made on first use.
  ShortestPathSearch& search(const Lattice& lattice) {
    if (!search_ || lattice_ != &lattice || uid_ != lattice.uid()) {
      search_.reset();  // give the old arrays back before mapping new ones
      search_ = std::make_unique<ShortestPathSearch>(lattice);
      lattice_ = &lattice;
      uid_ = lattice.uid();
    }
    return *search_;
  }
  /// Bytes of search state resident now (0 before the first search).
  std::size_t memory_bytes() const { return search_ ? search_->memory_bytes() : 0; }

 private:
  const Lattice* lattice_ = nullptr;
  std::uint64_t uid_ = 0;
  std::unique_ptr<ShortestPathSearch> search_;
};

}  // namespace helio::planning
