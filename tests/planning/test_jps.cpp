// Jump Point Search (planning/src/jps.cpp): exact against an independent Dijkstra over the
// cells (the no-corner-cutting move rule written out here, not the Lattice's), every returned
// path a walk over the lattice's allowed moves, the exchange lemma its pruning rests on, and
// the planner refusing objectives it cannot serve.
#include "planning/dijkstra.hpp"
#include "planning/grid_env.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/planning/jps.hpp"
#include "helio/planning/plan.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

using namespace helio::planning;
using helio::planning::test::GridEnv;
using helio::planning::test::spec_for;

namespace {

/// Independent edges (dijkstra.hpp's cell_edges) over the GridEnv's cells.
template <class Relax>
void cell_edges(const GridEnv& env, int nx, int ny, int nz, std::size_t u, Relax&& relax) {
  helio::planning::test::cell_edges(
      nx, ny, nz, [&](int i, int j, int k) { return !env.is_occupied(i, j, k); }, u, relax);
}

/// Random boxes (walls, pillars, slabs: long jumps and wall ends) plus random single cells.
void random_map(GridEnv& env, int nx, int ny, int nz, std::mt19937& rng, int boxes, double p_cell) {
  std::uniform_int_distribution<int> X(0, nx - 1), Y(0, ny - 1), Z(0, nz - 1), W(1, 6);
  for (int b = 0; b < boxes; ++b) {
    const int x0 = X(rng), y0 = Y(rng), z0 = Z(rng), w = W(rng), d = W(rng), h = W(rng);
    for (int k = z0; k < std::min(nz, z0 + h); ++k)
      for (int j = y0; j < std::min(ny, y0 + d); ++j)
        for (int i = x0; i < std::min(nx, x0 + w); ++i) env.set_occupied(i, j, k, true);
  }
  std::bernoulli_distribution cell(p_cell);
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        if (cell(rng)) env.set_occupied(i, j, k, true);
}

/// The path is a walk over the lattice's allowed moves from s to g whose length is cost.
void expect_valid_walk(const Lattice& lat, const GridPath& p, std::uint32_t s, std::uint32_t g) {
  ASSERT_FALSE(p.nodes.empty());
  EXPECT_EQ(p.nodes.front(), s);
  EXPECT_EQ(p.nodes.back(), g);
  double length = 0;
  for (std::size_t i = 1; i < p.nodes.size(); ++i) {
    const Eigen::Vector3i d = lat.coords(p.nodes[i]) - lat.coords(p.nodes[i - 1]);
    ASSERT_LE(d.cwiseAbs().maxCoeff(), 1) << "step " << i << " is not a lattice move";
    ASSERT_GT(d.cwiseAbs().maxCoeff(), 0) << "step " << i << " stands still";
    const int m = (d.z() + 1) * 9 + (d.y() + 1) * 3 + (d.x() + 1);
    const int move = m < 13 ? m : m - 1;  // lattice_moves() skips the centre
    ASSERT_TRUE((lat.move_mask(p.nodes[i - 1]) >> move) & 1u)
        << "step " << i << " is not an allowed move of the lattice";
    length += lat.move_length_m(move);
  }
  EXPECT_NEAR(length, p.cost_m, 1e-9 * std::max(1.0, p.cost_m));
}

struct Density {
  int boxes;
  double p_cell;
};

}  // namespace

// The exchange lemma of docs/planning.md, by enumeration: for moves a then b with b not within
// a, either a direct path is strictly shorter (octile of a + b below |a| + |b|), or a is within
// b (b strictly more diagonal), so b then a is as long and puts the more diagonal move first.
TEST(Jps, ExchangeLemmaHoldsForEveryPairOfMoves) {
  auto octile = [](int x, int y, int z) {
    int v[3] = {std::abs(x), std::abs(y), std::abs(z)};
    std::sort(v, v + 3);
    return std::sqrt(3.0) * v[0] + std::sqrt(2.0) * (v[1] - v[0]) + (v[2] - v[1]);
  };
  auto within = [](const Move& e, const Move& a) {  // e's components a subset of a's
    return (e.dx == 0 || e.dx == a.dx) && (e.dy == 0 || e.dy == a.dy) &&
           (e.dz == 0 || e.dz == a.dz);
  };
  int shorter = 0, swapped = 0;
  for (const Move& a : lattice_moves())
    for (const Move& b : lattice_moves()) {
      if (within(b, a)) continue;
      const double two = a.length_cells + b.length_cells;
      if (octile(a.dx + b.dx, a.dy + b.dy, a.dz + b.dz) < two - 1e-9) {
        ++shorter;
        continue;
      }
      EXPECT_TRUE(within(a, b)) << a.dx << a.dy << a.dz << " then " << b.dx << b.dy << b.dz;
      EXPECT_GT(b.length_cells, a.length_cells);
      ++swapped;
    }
  EXPECT_GT(shorter, 0);
  EXPECT_GT(swapped, 0);
  // The rule's tables agree with that reading of "within", and the bounding boxes of the
  // corner moves cover exactly the smallest box holding p = -d, 0 and n = b (so "all corner
  // moves allowed" is "that box free").
  const auto& r = JpsRules::get();
  auto bit = [](int x, int y, int z) { return 1u << ((z + 1) * 9 + (y + 1) * 3 + x + 1); };
  for (int d = 0; d < 26; ++d)
    for (int b = 0; b < 26; ++b) {
      const Move &a = lattice_moves()[d], &e = lattice_moves()[b];
      EXPECT_EQ(((r.within[d] >> b) & 1u) != 0, within(e, a));
      std::uint32_t box = 0, covered = bit(0, 0, 0);
      for (int z = std::min({-a.dz, e.dz, 0}); z <= std::max({-a.dz, e.dz, 0}); ++z)
        for (int y = std::min({-a.dy, e.dy, 0}); y <= std::max({-a.dy, e.dy, 0}); ++y)
          for (int x = std::min({-a.dx, e.dx, 0}); x <= std::max({-a.dx, e.dx, 0}); ++x)
            box |= bit(x, y, z);
      for (int c = 0; c < 26; ++c) {
        if (!((r.corners[d][b] >> c) & 1u)) continue;
        const Move& m = lattice_moves()[c];
        for (int z = std::min(0, m.dz); z <= std::max(0, m.dz); ++z)
          for (int y = std::min(0, m.dy); y <= std::max(0, m.dy); ++y)
            for (int x = std::min(0, m.dx); x <= std::max(0, m.dx); ++x) covered |= bit(x, y, z);
      }
      EXPECT_EQ(covered, box) << "d " << d << " b " << b;
    }
}

// Hundreds of random queries on random maps of five obstacle densities (one map in three cut by
// a closed wall): JPS's lengths equal
// Dijkstra's to 1e-9 relative, no-path cases agree, every path is a walk over allowed moves.
TEST(Jps, MatchesIndependentDijkstraOnRandomMaps) {
  const int nx = 22, ny = 17, nz = 12;
  const std::size_t n = std::size_t(nx) * ny * nz;
  std::mt19937 rng(2026);
  int queries = 0, found = 0, no_path = 0;
  for (const Density dens :
       {Density{0, 0.0}, Density{6, 0.03}, Density{14, 0.1}, Density{25, 0.2}, Density{10, 0.35}}) {
    for (int map = 0; map < 3; ++map) {
      GridEnv env(nx, ny, nz, 1.0, 0.0);
      random_map(env, nx, ny, nz, rng, dens.boxes, dens.p_cell);
      if (map == 2)  // a closed wall across the map: queries across it have no path
        for (int k = 0; k < nz; ++k)
          for (int j = 0; j < ny; ++j) env.set_occupied(nx / 2, j, k, true);
      const Lattice lat(env, spec_for(1.0, 0.0, nz));
      JumpPointSearch jps(lat);  // reused across this map's queries
      std::uniform_int_distribution<std::uint32_t> pick(0, std::uint32_t(n - 1));
      for (int src = 0; src < 5; ++src) {
        std::uint32_t s;
        do s = pick(rng);
        while (!lat.free(s));
        const auto d = helio::planning::test::dijkstra(
            n, s, [&](std::size_t u, auto&& relax) { cell_edges(env, nx, ny, nz, u, relax); });
        for (int q = 0; q < 9; ++q) {
          std::uint32_t g;
          do g = pick(rng);
          while (!lat.free(g));
          const GridPath p = jps.run(s, g);
          ++queries;
          ASSERT_EQ(p.found, std::isfinite(d[g])) << "density " << dens.p_cell << " map " << map;
          if (!p.found) {
            ++no_path;
            continue;
          }
          ++found;
          EXPECT_NEAR(p.cost_m, d[g], 1e-9 * std::max(1.0, d[g]))
              << "density " << dens.p_cell << " map " << map << " " << s << " -> " << g;
          expect_valid_walk(lat, p, s, g);
        }
      }
    }
  }
  EXPECT_EQ(queries, 675);
  EXPECT_GT(found, 400);  // not vacuous either way
  EXPECT_GT(no_path, 50);
}

// Through plan(): planner "jps" gives astar's length; objectives other than distance, privacy
// regions and the moving-sun time model are refused with an error naming the planner.
TEST(Jps, PlannerMatchesAstarAndRefusesNonGeometricRequests) {
  const int nx = 20, ny = 14, nz = 8;
  GridEnv env(nx, ny, nz, 2.0, 10.0);
  std::mt19937 rng(5);
  random_map(env, nx, ny, nz, rng, 12, 0.05);
  const Lattice lat(env, spec_for(2.0, 10.0, nz));
  PlanRequest req;
  req.objective = Objective::Length;
  req.resolution_m = 2;
  req.vehicle.z_min_m = 10;
  req.vehicle.z_max_m = 10 + 2.0 * (nz - 1);
  int compared = 0;
  for (std::uint32_t s = 3; s < lat.size() && compared < 20; s += 37) {
    const std::uint32_t g = (s * 7919u) % lat.size();
    if (!lat.free(s) || !lat.free(g)) continue;
    req.start = lat.position(s);
    req.goal = lat.position(g);
    req.planner = "astar";
    const auto a = plan(env, lat, req);
    req.planner = "jps";
    const auto j = plan(env, lat, req);
    ASSERT_EQ(a.status, j.status) << j.reason;
    EXPECT_EQ(j.planner, "jps");
    if (a.status == PlanStatus::Found) {
      EXPECT_NEAR(j.metrics.path_length_m, a.metrics.path_length_m, 1e-9 * a.metrics.path_length_m);
    }
    ++compared;
  }
  EXPECT_EQ(compared, 20);
  auto refused = [&](PlanRequest r, const std::string& word) {
    r.planner = "jps";
    try {
      plan(env, lat, r);
      ADD_FAILURE() << "accepted: " << word;
    } catch (const helio::RangeError& e) {
      EXPECT_NE(std::string(e.what()).find("'jps'"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(word), std::string::npos) << e.what();
    }
  };
  for (Objective o : {Objective::Energy, Objective::Time}) {
    PlanRequest r = req;
    r.objective = o;
    refused(r, to_string(o));
  }
  PlanRequest priv = req;
  PrivacyModel pm;
  pm.centers.emplace_back(1000, 1000, 1000);
  pm.c1_m = 1;
  pm.c2_m = 2;
  priv.privacy = pm;
  refused(priv, "privacy");
  priv.objective = Objective::Privacy;
  refused(priv, "privacy");
  PlanRequest moving = req;
  moving.time_model = TimeModel::Exact;
  refused(moving, "moving-sun");
}
