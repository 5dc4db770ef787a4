// Lattice construction, no corner cutting, supercover line of sight, and A* against an
// independent Dijkstra.
#include "helio/planning/astar.hpp"
#include "helio/planning/lattice.hpp"
#include "planning/dijkstra.hpp"
#include "planning/grid_env.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <queue>
#include <random>

using namespace helio::planning;
using helio::planning::test::GridEnv;
using helio::planning::test::spec_for;

namespace {

/// Independent rule: a move from (i,j,k) by (dx,dy,dz) is allowed iff every cell
/// (i + a dx, j + b dy, k + c dz), a, b, c in {0, 1}, is inside and free.
bool allowed(const GridEnv& env, int nx, int ny, int nz, int i, int j, int k, int dx, int dy,
             int dz) {
  for (int a = 0; a <= 1; ++a)
    for (int b = 0; b <= 1; ++b)
      for (int c = 0; c <= 1; ++c) {
        const int x = i + a * dx, y = j + b * dy, z = k + c * dz;
        if (x < 0 || y < 0 || z < 0 || x >= nx || y >= ny || z >= nz) return false;
        if (env.is_occupied(x, y, z)) return false;
      }
  return true;
}

/// Textbook Dijkstra on the same rule, written independently of the library.
double dijkstra(const GridEnv& env, int nx, int ny, int nz, int s, int g, double r) {
  const auto edges = [&](std::size_t node, const auto& relax) {
    const int u = static_cast<int>(node);
    const int i = u % nx, j = (u / nx) % ny, k = u / (nx * ny);
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          if (!dx && !dy && !dz) continue;
          if (!allowed(env, nx, ny, nz, i, j, k, dx, dy, dz)) continue;
          const int v = ((k + dz) * ny + (j + dy)) * nx + (i + dx);
          relax(static_cast<std::size_t>(v), r * std::sqrt(double(dx * dx + dy * dy + dz * dz)));
        }
  };
  return helio::planning::test::dijkstra(std::size_t(nx * ny * nz), std::size_t(s),
                                         edges)[std::size_t(g)];
}

// Exact test whether the segment between integer points a and b touches the closed unit cube
// centred on integer point c: t in [0,1] with |a + t (b - a) - c|_inf <= 1/2, in integers.
bool touches(const Eigen::Vector3i& a, const Eigen::Vector3i& b, const Eigen::Vector3i& c) {
  // Interval of t as fractions lo_n/lo_d .. hi_n/hi_d, start [0, 1].
  long lo_n = 0, lo_d = 1, hi_n = 1, hi_d = 1;
  for (int ax = 0; ax < 3; ++ax) {
    const long d = b[ax] - a[ax], off = c[ax] - a[ax];
    if (d == 0) {
      if (std::abs(off) * 2 > 1) return false;
      continue;
    }
    // |t d - off| <= 1/2  <=>  t in [(2 off - 1) / (2 d), (2 off + 1) / (2 d)] (swap if d < 0)
    long n1 = 2 * off - 1, n2 = 2 * off + 1, den = 2 * d;
    if (den < 0) {
      n1 = -n1;
      n2 = -n2;
      den = -den;
      std::swap(n1, n2);
    }
    if (n1 * lo_d > lo_n * den) {
      lo_n = n1;
      lo_d = den;
    }
    if (n2 * hi_d < hi_n * den) {
      hi_n = n2;
      hi_d = den;
    }
  }
  return lo_n * hi_d <= hi_n * lo_d;
}

}  // namespace

TEST(Lattice, FreeCellsAndMovesMatchIndependentRule) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 50; ++trial) {
    const int nx = 5, ny = 4, nz = 3;
    GridEnv env(nx, ny, nz, 2.0, 10.0);
    env.randomise(rng, 0.25, 0.5);
    const Lattice lat(env, spec_for(2.0, 10.0, nz));
    ASSERT_EQ(lat.nx(), nx);
    ASSERT_EQ(lat.ny(), ny);
    ASSERT_EQ(lat.nz(), nz);
    for (int k = 0; k < nz; ++k)
      for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i) {
          const auto v = lat.index(i, j, k);
          ASSERT_EQ(lat.free(v), !env.is_occupied(i, j, k));
          ASSERT_EQ(lat.position(v).x(), (i + 0.5) * 2.0);
          ASSERT_EQ(lat.position(v).z(), 10.0 + 2.0 * k);
          for (int m = 0; m < 26; ++m) {
            const auto& mv = lattice_moves()[m];
            const bool want =
                !env.is_occupied(i, j, k) && allowed(env, nx, ny, nz, i, j, k, mv.dx, mv.dy, mv.dz);
            ASSERT_EQ(((lat.move_mask(v) >> m) & 1u) != 0, want)
                << "cell " << i << "," << j << "," << k << " move " << m;
          }
        }
  }
}

TEST(Lattice, NoCornerCutting) {
  GridEnv env(2, 2, 2, 1.0, 0.0);
  env.set_occupied(1, 0, 0, true);  // one cell of the 2x2x2 box blocked
  const Lattice lat(env, spec_for(1.0, 0.0, 2));
  const auto v = lat.index(0, 0, 0);
  auto has = [&](int dx, int dy, int dz) {
    for (int m = 0; m < 26; ++m) {
      const auto& mv = lattice_moves()[m];
      if (mv.dx == dx && mv.dy == dy && mv.dz == dz) return ((lat.move_mask(v) >> m) & 1u) != 0;
    }
    return false;
  };
  EXPECT_FALSE(has(1, 0, 0));  // into the obstacle
  EXPECT_FALSE(has(1, 1, 0));  // face diagonal past its edge
  EXPECT_FALSE(has(1, 0, 1));
  EXPECT_FALSE(has(1, 1, 1));  // cube diagonal: its box contains the obstacle
  EXPECT_TRUE(has(0, 1, 0));
  EXPECT_TRUE(has(0, 1, 1));  // box {(0,0,0),(0,1,0),(0,0,1),(0,1,1)} is free
  EXPECT_TRUE(has(0, 0, 1));
}

TEST(Lattice, LineOfSightIsExactSupercover) {
  std::mt19937 rng(11);
  const int nx = 7, ny = 6, nz = 3;
  for (int trial = 0; trial < 40; ++trial) {
    GridEnv env(nx, ny, nz, 1.0, 0.0);
    env.randomise(rng, 0.15, 1.0);
    const Lattice lat(env, spec_for(1.0, 0.0, nz));
    std::uniform_int_distribution<std::uint32_t> pick(0, lat.size() - 1);
    for (int q = 0; q < 200; ++q) {
      const auto a = pick(rng), b = pick(rng);
      const auto ca = lat.coords(a), cb = lat.coords(b);
      bool want = true;
      for (int k = 0; k < nz && want; ++k)
        for (int j = 0; j < ny && want; ++j)
          for (int i = 0; i < nx && want; ++i)
            if (env.is_occupied(i, j, k) && touches(ca, cb, Eigen::Vector3i(i, j, k))) want = false;
      ASSERT_EQ(lat.line_of_sight(a, b), want)
          << ca.transpose() << " -> " << cb.transpose() << " trial " << trial;
    }
  }
}

TEST(Lattice, LineOfSightThroughADiagonalGap) {
  // Two cells touching only at an edge: a segment through that edge is blocked.
  GridEnv env(2, 2, 1, 1.0, 0.0);
  env.set_occupied(1, 0, 0, true);
  env.set_occupied(0, 1, 0, true);
  const Lattice lat(env, spec_for(1.0, 0.0, 1));
  EXPECT_FALSE(lat.line_of_sight(lat.index(0, 0, 0), lat.index(1, 1, 0)));
}

TEST(AStar, MatchesDijkstraOnRandomLattices) {
  std::mt19937 rng(3);
  int found = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const int nx = 6 + trial % 5, ny = 6, nz = 3 + trial % 2;
    const double r = 1.5;
    GridEnv env(nx, ny, nz, r, 5.0);
    env.randomise(rng, 0.3, 1.0);
    const Lattice lat(env, spec_for(r, 5.0, nz));
    std::uniform_int_distribution<std::uint32_t> pick(0, lat.size() - 1);
    const auto s = pick(rng), g = pick(rng);
    const double want = dijkstra(env, nx, ny, nz, int(s), int(g), r);
    ShortestPathSearch sp(lat);
    for (auto kind : {QueueKind::Bucket, QueueKind::Radix, QueueKind::BinaryHeap}) {
      const auto p = sp.run(s, g, kind);
      ASSERT_EQ(p.found, std::isfinite(want)) << trial;
      if (!p.found) continue;
      ASSERT_NEAR(p.cost_m, want, 1e-9 * std::max(1.0, want)) << trial;
      // The returned nodes form a valid path whose length is the cost.
      double len = 0;
      for (std::size_t i = 0; i + 1 < p.nodes.size(); ++i) {
        const auto a = lat.coords(p.nodes[i]), b = lat.coords(p.nodes[i + 1]);
        const Eigen::Vector3i d = b - a;
        ASSERT_LE(d.cwiseAbs().maxCoeff(), 1);
        ASSERT_TRUE(allowed(env, nx, ny, nz, a.x(), a.y(), a.z(), d.x(), d.y(), d.z()));
        len += r * d.cast<double>().norm();
      }
      ASSERT_NEAR(len, want, 1e-9 * std::max(1.0, want));
      ASSERT_EQ(p.nodes.front(), s);
      ASSERT_EQ(p.nodes.back(), g);
    }
    if (std::isfinite(want)) ++found;
    // Smoothed path: every segment has line of sight and it is no longer than the A* path.
    const auto p = sp.run(s, g);
    if (p.found) {
      const auto sm = smooth_path(lat, p.nodes);
      double len = 0;
      for (std::size_t i = 0; i + 1 < sm.size(); ++i) {
        ASSERT_TRUE(lat.line_of_sight(sm[i], sm[i + 1]));
        len += (lat.position(sm[i + 1]) - lat.position(sm[i])).norm();
      }
      ASSERT_LE(len, p.cost_m + 1e-9);
    }
  }
  EXPECT_GT(found, 60);  // the random instances are not all disconnected
}

// Canonical pruning only acts where a node's whole 3x3x3 neighbourhood is free, so it needs
// larger, sparser lattices than the test above: there, with and without pruning, as A* and as
// Dijkstra (weight 0), every queue must still give the independent Dijkstra's cost.
TEST(AStar, CanonicalPruningStaysExactOnSparseLattices) {
  std::mt19937 rng(11);
  int compared = 0;
  std::size_t generated_pruned = 0, generated_full = 0;
  for (int trial = 0; trial < 60; ++trial) {
    const int nx = 12 + trial % 7, ny = 10 + trial % 5, nz = 5 + trial % 3;
    const double r = 2.0;
    GridEnv env(nx, ny, nz, r, 5.0);
    env.randomise(rng, 0.02 + 0.01 * (trial % 8), 1.0);
    // A few solid walls with gaps, so that paths bend round obstacles in open space.
    std::uniform_int_distribution<int> wx(2, nx - 3), wy(0, ny - 1), wz(0, nz - 1);
    for (int w = 0; w < trial % 4; ++w) {
      const int x = wx(rng), gap_y = wy(rng), gap_z = wz(rng);
      for (int y = 0; y < ny; ++y)
        for (int z = 0; z < nz; ++z)
          if (std::abs(y - gap_y) > 1 || std::abs(z - gap_z) > 1) env.set_occupied(x, y, z, true);
    }
    const Lattice lat(env, spec_for(r, 5.0, nz));
    ShortestPathSearch sp(lat);
    std::uniform_int_distribution<std::uint32_t> pick(0, lat.size() - 1);
    for (int q = 0; q < 5; ++q) {
      const auto s = pick(rng), g = pick(rng);
      if (!lat.free(s) || !lat.free(g)) continue;
      const double want = dijkstra(env, nx, ny, nz, int(s), int(g), r);
      for (double w : {1.0, 0.0})
        for (auto kind : {QueueKind::Bucket, QueueKind::BinaryHeap})
          for (bool canonical : {true, false}) {
            const auto p = sp.run(s, g, kind, SIZE_MAX, w, canonical);
            ASSERT_EQ(p.found, std::isfinite(want)) << trial;
            if (!p.found) continue;
            ASSERT_NEAR(p.cost_m, want, 1e-9 * std::max(1.0, want)) << trial << " w " << w;
            double len = 0;
            for (std::size_t i = 0; i + 1 < p.nodes.size(); ++i) {
              const auto a = lat.coords(p.nodes[i]), b = lat.coords(p.nodes[i + 1]);
              const Eigen::Vector3i d = b - a;
              ASSERT_TRUE(allowed(env, nx, ny, nz, a.x(), a.y(), a.z(), d.x(), d.y(), d.z()));
              len += r * d.cast<double>().norm();
            }
            ASSERT_NEAR(len, want, 1e-9 * std::max(1.0, want));
            (canonical ? generated_pruned : generated_full) += p.generated;
            ++compared;
          }
    }
  }
  EXPECT_GT(compared, 600);
  // The pruning is really on (these lattices are small, so much of them is next to a wall).
  EXPECT_LT(double(generated_pruned), 0.9 * double(generated_full));

  // In open space it examines far fewer successors, and still finds the octile distance.
  GridEnv open(30, 30, 10, 1.0, 5.0);
  const Lattice lat(open, spec_for(1.0, 5.0, 10));
  ShortestPathSearch sp(lat);
  const auto s = lat.index(1, 2, 1), g = lat.index(27, 20, 8);
  const auto pruned = sp.run(s, g, QueueKind::Bucket, SIZE_MAX, 0.0, true);
  const auto full = sp.run(s, g, QueueKind::Bucket, SIZE_MAX, 0.0, false);
  // |d| = (26, 18, 7): 7 cube diagonals, 11 face diagonals, 8 straight moves.
  const double octile = 7 * std::sqrt(3.0) + 11 * std::sqrt(2.0) + 8;
  ASSERT_TRUE(pruned.found && full.found);
  EXPECT_NEAR(pruned.cost_m, octile, 1e-9);
  EXPECT_NEAR(full.cost_m, octile, 1e-9);
  EXPECT_LT(double(pruned.generated), 0.5 * double(full.generated));
}

// In open space every node of the region of optimal paths has the same f (the octile heuristic
// is exact there), and the goal is its deepest node. The bucket queue's dive among equal f
// expands only the nodes of one optimal path; the binary heap, popping equal f smaller g
// first, expands the region before the goal. Truth: the path's own node count, and the size
// of the box of nodes between start and goal that the region fills.
TEST(AStar, OnAPlateauOfEqualFTheBucketQueueDivesAlongOnePath) {
  GridEnv open(30, 30, 12, 1.0, 5.0);
  const Lattice lat(open, spec_for(1.0, 5.0, 12));
  ShortestPathSearch sp(lat);
  const auto s = lat.index(1, 2, 1), g = lat.index(27, 20, 8);
  const double octile = 7 * std::sqrt(3.0) + 11 * std::sqrt(2.0) + 8;  // |d| = (26, 18, 7)
  const auto dive = sp.run(s, g, QueueKind::Bucket);
  const auto heap = sp.run(s, g, QueueKind::BinaryHeap);
  ASSERT_TRUE(dive.found && heap.found);
  EXPECT_NEAR(dive.cost_m, octile, 1e-9);
  EXPECT_NEAR(heap.cost_m, octile, 1e-9);
  // 26 moves: 27 nodes, the goal's pop included.
  EXPECT_EQ(dive.nodes.size(), 27u);
  EXPECT_EQ(dive.expanded, dive.nodes.size());
  EXPECT_GT(heap.expanded, 10 * dive.expanded);
  // Both stay inside the start-goal box (27 x 19 x 8 nodes): no node off an optimal path.
  EXPECT_LE(heap.expanded, 27u * 19u * 8u);
}
