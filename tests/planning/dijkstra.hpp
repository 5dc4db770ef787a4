// Textbook Dijkstra for the planning tests' independent references, written without the
// library: the tests compare the planners' optimal costs with it.
#pragma once

#include <cmath>
#include <cstddef>
#include <functional>
#include <queue>
#include <utility>
#include <vector>

namespace helio::planning::test {

/// Shortest distances from `source` over nodes 0 .. n-1; `edges(u, relax)` calls
/// relax(v, w) for every edge u -> v of weight w >= 0. Unreached nodes are infinite.
template <class Edges>
std::vector<double> dijkstra(std::size_t n, std::size_t source, Edges&& edges) {
  std::vector<double> d(n, INFINITY);
  using Entry = std::pair<double, std::size_t>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<>> q;
  d[source] = 0;
  q.emplace(0, source);
  while (!q.empty()) {
    const auto [du, u] = q.top();
    q.pop();
    if (du > d[u]) continue;
    edges(u, [&, from = du](std::size_t v, double w) {
      if (from + w < d[v]) {
        d[v] = from + w;
        q.emplace(d[v], v);
      }
    });
  }
  return d;
}

}  // namespace helio::planning::test
