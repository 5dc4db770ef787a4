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

/// The 26-connected voxel graph as independent truth, from the cells alone (not the Lattice):
/// a free cell (`is_free(i, j, k)`, false outside nx x ny x nz) is a node at index
/// (k ny + j) nx + i; a move is an edge when every cell of its bounding box is free; it costs
/// its length in cells. Calls relax(v, w) for each edge out of u.
template <class IsFree, class Relax>
void cell_edges(int nx, int ny, int nz, IsFree&& is_free, std::size_t u, Relax&& relax) {
  const int x = int(u % nx), y = int(u / nx % ny), z = int(u / nx / ny);
  auto free_cell = [&](int i, int j, int k) {
    return i >= 0 && j >= 0 && k >= 0 && i < nx && j < ny && k < nz && is_free(i, j, k);
  };
  if (!free_cell(x, y, z)) return;
  for (int dz = -1; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        if (!dx && !dy && !dz) continue;
        bool ok = true;
        for (int a = 0; a <= (dz != 0) && ok; ++a)
          for (int b = 0; b <= (dy != 0) && ok; ++b)
            for (int c = 0; c <= (dx != 0) && ok; ++c)
              ok = free_cell(x + c * dx, y + b * dy, z + a * dz);
        if (ok)
          relax(std::size_t((z + dz) * ny + (y + dy)) * nx + std::size_t(x + dx),
                std::sqrt(double(dx * dx + dy * dy + dz * dz)));
      }
}

}  // namespace helio::planning::test
