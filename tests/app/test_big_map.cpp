// Batches on big voxel maps (issue 14 item 1) and the block lattice (items 1-3): exact answers
// against an independent Dijkstra on maps of bench_bigmap's generator, reused search state
// giving the same answers as fresh searches (across generation wraps), memory accounting, the
// lazy lattice evaluating only what a search reads, and `helio plan --summary-only`.
#include "app/big_map_gen.hpp"
#include "planning/dijkstra.hpp"
#include "support/cli.hpp"
#include "support/files.hpp"

#include "helio/planning/astar.hpp"
#include "helio/planning/jps.hpp"
#include "helio/planning/plan.hpp"
#include "helio/planning/plan_workspace.hpp"
#include "helio/planning/prism_scene.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <queue>
#include <sstream>
#include <unordered_map>

using namespace helio;
using namespace helio::planning;
using helio::test::BigMapKind;

namespace {

/// The lattice `helio plan --map` lays over a voxel map: one node per cell centre.
LatticeSpec cell_spec(const app::VoxelGridEnvironment& env, bool lazy = false) {
  LatticeSpec s;
  s.resolution_m = 1;
  s.z_min_m = 0.5;
  s.z_max_m = env.nz() - 0.5;
  s.lazy = lazy;
  return s;
}

/// Independent truth from the voxel cells alone (not the Lattice): a cell is a node when free;
/// a move is an edge when every cell of its bounding box is free; it costs its length.
template <class Relax>
void voxel_edges(const app::VoxelGridEnvironment& env, std::size_t u, Relax&& relax) {
  planning::test::cell_edges(
      env.nx(), env.ny(), env.nz(),
      [&](int i, int j, int k) { return !env.cell_occupied(i, j, k); }, u, relax);
}

/// Free cells picked by SplitMix64 (deterministic).
std::vector<std::uint32_t> free_cells(const app::VoxelGridEnvironment& env, int count,
                                      std::uint64_t seed) {
  std::vector<std::uint32_t> out;
  const std::size_t n = std::size_t(env.nx()) * env.ny() * env.nz();
  while (int(out.size()) < count) {
    const auto c = std::uint32_t(helio::test::splitmix64(seed) % n);
    const int x = int(c % env.nx()), y = int(c / env.nx() % env.ny()),
              z = int(c / env.nx() / env.ny());
    if (!env.cell_occupied(x, y, z)) out.push_back(c);
  }
  return out;
}

class BigMapExact : public ::testing::TestWithParam<BigMapKind> {};

// plan() with a reused workspace (astar and dijkstra) against Dijkstra over the voxel cells.
TEST_P(BigMapExact, PlanWithWorkspaceMatchesIndependentDijkstra) {
  const auto env = helio::test::make_big_map(GetParam(), 72, 40, 30, 5);
  const Lattice lat(*env, cell_spec(*env));
  ASSERT_EQ(lat.size(), std::size_t(72) * 40 * 30);
  const auto pts = free_cells(*env, 40, 99);
  PlanWorkspace ws;
  PlanRequest req;
  req.objective = Objective::Length;
  req.vehicle.z_min_m = 0.5;
  req.vehicle.z_max_m = env->nz() - 0.5;
  int reached = 0;
  for (int s = 0; s < 8; ++s) {
    const auto d = planning::test::dijkstra(
        lat.size(), pts[s], [&](std::size_t u, auto&& relax) { voxel_edges(*env, u, relax); });
    for (int g = 8; g < 40; g += 4)
      for (const char* planner : {"astar", "dijkstra", "smoothed_astar"}) {
        req.planner = planner;
        req.start = lat.position(pts[s]);
        req.goal = lat.position(pts[g]);
        const auto r = plan(*env, lat, req, ws);
        if (!std::isfinite(d[pts[g]])) {
          EXPECT_EQ(r.status, PlanStatus::NoPath) << planner;
          continue;
        }
        ASSERT_EQ(r.status, PlanStatus::Found) << planner << " " << r.reason;
        if (std::string(planner) == "smoothed_astar")  // shortcuts never lengthen the path
          EXPECT_LE(r.metrics.path_length_m, d[pts[g]] + 1e-9);
        else
          EXPECT_NEAR(r.metrics.path_length_m, d[pts[g]], 1e-9) << planner;
        ++reached;
      }
  }
  EXPECT_GT(reached, 60);  // most pairs are connected: the comparison is not vacuous
}

double dijkstra_to(const app::VoxelGridEnvironment& env, std::size_t s, std::size_t t);

/// The path is a walk over the lattice's allowed moves (every node of every jump) from s to g.
void expect_lattice_walk(const Lattice& lat, const GridPath& p, std::uint32_t s, std::uint32_t g) {
  ASSERT_FALSE(p.nodes.empty());
  EXPECT_EQ(p.nodes.front(), s);
  EXPECT_EQ(p.nodes.back(), g);
  for (std::size_t i = 1; i < p.nodes.size(); ++i) {
    const Eigen::Vector3i d = lat.coords(p.nodes[i]) - lat.coords(p.nodes[i - 1]);
    ASSERT_EQ(d.cwiseAbs().maxCoeff(), 1) << "step " << i;
    const int b = (d.z() + 1) * 9 + (d.y() + 1) * 3 + d.x() + 1;
    ASSERT_TRUE((lat.move_mask(p.nodes[i - 1]) >> (b < 13 ? b : b - 1)) & 1u) << "step " << i;
  }
}

// Jump Point Search, reused across queries, and planner jps through plan(), against Dijkstra
// over the voxel cells on the generator's maps.
TEST_P(BigMapExact, JpsMatchesIndependentDijkstra) {
  const auto env = helio::test::make_big_map(GetParam(), 72, 40, 30, 5);
  const Lattice lat(*env, cell_spec(*env));
  const auto pts = free_cells(*env, 80, 1234);
  JumpPointSearch jps(lat);
  PlanRequest req;
  req.objective = Objective::Length;
  req.planner = "jps";
  req.vehicle.z_min_m = 0.5;
  req.vehicle.z_max_m = env->nz() - 0.5;
  int reached = 0, unreached = 0;
  for (int s = 0; s < 10; ++s) {
    const auto d = planning::test::dijkstra(
        lat.size(), pts[s], [&](std::size_t u, auto&& relax) { voxel_edges(*env, u, relax); });
    for (int g = 10; g < 80; g += 3) {
      const auto gp = jps.run(pts[s], pts[g]);
      ASSERT_EQ(gp.found, std::isfinite(d[pts[g]])) << s << " -> " << g;
      if (!gp.found) {
        ++unreached;
        continue;
      }
      EXPECT_NEAR(gp.cost_m, d[pts[g]], 1e-9 * d[pts[g]]) << s << " -> " << g;
      expect_lattice_walk(lat, gp, pts[s], pts[g]);
      ++reached;
      if (g % 9 == 1) {  // and through plan(), as `helio plan --map --planner jps` calls it
        req.start = lat.position(pts[s]);
        req.goal = lat.position(pts[g]);
        const auto r = plan(*env, lat, req);
        ASSERT_EQ(r.status, PlanStatus::Found) << r.reason;
        EXPECT_NEAR(r.metrics.path_length_m, d[pts[g]], 1e-9 * d[pts[g]]);
      }
    }
  }
  EXPECT_GT(reached, 100);  // of 240 pairs: the comparison is not vacuous
  EXPECT_EQ(reached + unreached, 240);
}

// The full-size maps (896 x 390 x 255) on a lazy lattice: short JPS queries against the
// early-exit Dijkstra over the voxel cells.
TEST_P(BigMapExact, JpsFullSizeMapShortQueriesMatchDijkstra) {
  const auto env = helio::test::make_big_map(GetParam(), 896, 390, 255, 20261222);
  const Lattice lat(*env, cell_spec(*env, true));
  JumpPointSearch jps(lat);
  std::uint64_t st = 77;
  int found = 0;
  for (int q = 0; q < 12; ++q) {
    const auto s = free_cells(*env, 1, st + q)[0];
    const auto c = lat.coords(s);
    std::uint32_t g = s;
    for (int tries = 0; tries < 1000 && g == s; ++tries) {  // a free cell within 15 cells
      const int x = c.x() + helio::test::rand_int(st, -15, 15);
      const int y = c.y() + helio::test::rand_int(st, -15, 15);
      const int z = c.z() + helio::test::rand_int(st, -15, 15);
      if (lat.inside(x, y, z) && !env->cell_occupied(x, y, z)) g = lat.index(x, y, z);
    }
    ASSERT_NE(g, s);
    const double d = dijkstra_to(*env, s, g);
    const auto gp = jps.run(s, g);
    ASSERT_EQ(gp.found, std::isfinite(d)) << q;
    if (gp.found) {
      EXPECT_NEAR(gp.cost_m, d, 1e-9 * d) << q;
      expect_lattice_walk(lat, gp, s, g);
      ++found;
    }
  }
  EXPECT_GT(found, 6);
}

INSTANTIATE_TEST_SUITE_P(Maps, BigMapExact, ::testing::Values(BigMapKind::City, BigMapKind::Cave),
                         [](const ::testing::TestParamInfo<BigMapKind>& p) {
                           return std::string(p.param == BigMapKind::City ? "City" : "Cave");
                         });

/// Dijkstra over the voxel cells from s, stopped when t is settled (hash map: on the full-size
/// map only the settled ball is stored). Infinite when t is unreachable.
double dijkstra_to(const app::VoxelGridEnvironment& env, std::size_t s, std::size_t t) {
  std::unordered_map<std::size_t, double> d{{s, 0.0}};
  using E = std::pair<double, std::size_t>;
  std::priority_queue<E, std::vector<E>, std::greater<>> q;
  q.emplace(0.0, s);
  while (!q.empty()) {
    const auto [du, u] = q.top();
    q.pop();
    if (du > d[u]) continue;
    if (u == t) return du;
    voxel_edges(env, u, [&, from = du](std::size_t v, double w) {
      const auto it = d.find(v);
      if (it == d.end() || from + w < it->second) {
        d[v] = from + w;
        q.emplace(from + w, v);
      }
    });
  }
  return INFINITY;
}

// The full-size maps (896 x 390 x 255), a handful of short queries each, on a lazy lattice
// (only the blocks the searches read are evaluated), against the early-exit Dijkstra.
TEST_P(BigMapExact, FullSizeMapShortQueriesMatchDijkstra) {
  const auto env = helio::test::make_big_map(GetParam(), 896, 390, 255, 20261222);
  const Lattice lat(*env, cell_spec(*env, true));
  PlanWorkspace ws;
  std::uint64_t st = 31;
  int found = 0;
  for (int q = 0; q < 6; ++q) {
    const auto s = free_cells(*env, 1, st + q)[0];
    const auto c = lat.coords(s);
    std::uint32_t g = s;
    for (int tries = 0; tries < 1000 && g == s; ++tries) {  // a free cell within 12 cells
      const int x = c.x() + helio::test::rand_int(st, -12, 12);
      const int y = c.y() + helio::test::rand_int(st, -12, 12);
      const int z = c.z() + helio::test::rand_int(st, -12, 12);
      if (lat.inside(x, y, z) && !env->cell_occupied(x, y, z)) g = lat.index(x, y, z);
    }
    ASSERT_NE(g, s);
    const double d = dijkstra_to(*env, s, g);
    const auto gp = ws.search(lat).run(s, g);
    ASSERT_EQ(gp.found, std::isfinite(d)) << q;
    if (gp.found) {
      EXPECT_NEAR(gp.cost_m, d, 1e-9) << q;
      ++found;
    }
  }
  EXPECT_GT(found, 2);
  EXPECT_LT(lat.blocks_evaluated(), lat.blocks_total() / 4);
}

// A reused search gives what a fresh one gives, query after query, across generation wraps
// (one every 127 searches), for every queue kind, with and without pruning.
TEST(BigMap, ReusedSearchEqualsFreshSearches) {
  const auto env = helio::test::make_big_map(BigMapKind::City, 60, 36, 24, 11);
  const Lattice lat(*env, cell_spec(*env));
  const auto pts = free_cells(*env, 2 * 300, 3);
  ShortestPathSearch reused(lat);
  const QueueKind kinds[] = {QueueKind::Bucket, QueueKind::Radix, QueueKind::BinaryHeap};
  for (int q = 0; q < 300; ++q) {
    const QueueKind kind = kinds[q % 3];
    const bool canonical = q % 2 == 0;
    ShortestPathSearch fresh(lat);
    const auto a = reused.run(pts[2 * q], pts[2 * q + 1], kind, SIZE_MAX, 1.0, canonical);
    const auto b = fresh.run(pts[2 * q], pts[2 * q + 1], kind, SIZE_MAX, 1.0, canonical);
    ASSERT_EQ(a.found, b.found) << "query " << q;
    EXPECT_EQ(a.cost_m, b.cost_m) << "query " << q;
    EXPECT_EQ(a.nodes, b.nodes) << "query " << q;
    EXPECT_EQ(a.expanded, b.expanded) << "query " << q;
  }
}

// The voxel map holds one bit per cell; the lattice at most a byte per node plus its block
// table, and nothing for uniform blocks.
TEST(BigMap, MemoryAccountingMatchesItsDefinition) {
  const auto env = helio::test::make_big_map(BigMapKind::City, 100, 70, 50, 2);
  const std::size_t cells = std::size_t(100) * 70 * 50;
  EXPECT_EQ(env->memory_bytes(), sizeof(app::VoxelGridEnvironment) + (cells + 63) / 64 * 8);
  const Lattice lat(*env, cell_spec(*env));
  const std::size_t blocks = std::size_t(7) * 5 * 4;  // ceil(100/16) x ceil(70/16) x ceil(50/16)
  EXPECT_EQ(lat.blocks_total(), blocks);
  EXPECT_EQ(lat.blocks_evaluated(), blocks);
  EXPECT_LT(lat.blocks_stored(), blocks);  // open sky above the boxes is shared
  EXPECT_EQ(lat.memory_bytes(),
            sizeof(Lattice) + blocks * sizeof(void*) +
                lat.blocks_stored() * (4096 + sizeof(std::shared_ptr<const std::uint8_t[]>)));
  EXPECT_LE(double(env->memory_bytes() + lat.memory_bytes()) / double(cells), 2.0);
}

// Lazy and eager lattices agree node by node (free, move_mask), whatever order the lazy one
// is read in, on a voxel map and on a prism scene with clearance and extra blocked nodes.
TEST(BigMap, LazyLatticeEqualsEager) {
  const auto env = helio::test::make_big_map(BigMapKind::Cave, 50, 34, 40, 8);
  const Lattice eager(*env, cell_spec(*env));
  const Lattice lazy(*env, cell_spec(*env, true));
  EXPECT_EQ(lazy.blocks_evaluated(), 0u);
  std::uint64_t st = 17;
  for (std::uint32_t q = 0; q < eager.size(); ++q) {
    const auto v = std::uint32_t(helio::test::splitmix64(st) % eager.size());
    ASSERT_EQ(lazy.move_mask(v), eager.move_mask(v)) << v;
    ASSERT_EQ(lazy.free(v), eager.free(v)) << v;
  }
  for (std::uint32_t v = 0; v < eager.size(); ++v) ASSERT_EQ(lazy.move_mask(v), eager.move_mask(v));

  PrismSceneConfig cfg;
  cfg.bounds = Eigen::AlignedBox3d(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(120, 90, 60));
  cfg.prisms.emplace_back(Eigen::Vector3d(20, 20, 0), Eigen::Vector3d(45, 38, 40));
  cfg.prisms.emplace_back(Eigen::Vector3d(70, 50, 0), Eigen::Vector3d(90, 80, 55));
  const PrismScene scene(cfg);
  LatticeSpec s;
  s.resolution_m = 2;
  s.clearance_m = 3;
  s.z_min_m = 4;
  s.z_max_m = 58;
  auto blocked = [](const Eigen::Vector3d& p) {
    return (p - Eigen::Vector3d(60, 30, 30)).norm() < 9;
  };
  const Lattice e2(scene, s, blocked);
  s.lazy = true;
  const Lattice l2(scene, s, blocked);
  for (std::uint32_t v = e2.size(); v-- > 0;) {
    ASSERT_EQ(l2.free(v), e2.free(v)) << v;
    ASSERT_EQ(l2.move_mask(v), e2.move_mask(v)) << v;
  }
}

// A lazy lattice over an 11.4 km x 6.1 km city at 2 m and 40 .. 120 m (about 700 M nodes)
// evaluates nothing up front, and a short search evaluates only blocks near its path.
TEST(BigMap, LazyLatticeOnAHugeCityTouchesOnlyWhatTheSearchReads) {
  PrismSceneConfig cfg;
  cfg.bounds = Eigen::AlignedBox3d(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(11400, 6100, 150));
  cfg.prisms.emplace_back(Eigen::Vector3d(5050, 3000, 0), Eigen::Vector3d(5070, 3100, 100));
  const PrismScene scene(cfg);
  LatticeSpec s;
  s.resolution_m = 2;
  s.z_min_m = 40;
  s.z_max_m = 120;
  s.lazy = true;
  const Lattice lat(scene, s);
  EXPECT_GT(double(lat.size()), 7e8);
  EXPECT_EQ(lat.blocks_evaluated(), 0u);
  const std::size_t table_bytes = lat.memory_bytes();
  EXPECT_LE(table_bytes, sizeof(Lattice) + lat.blocks_total() * sizeof(void*));

  const auto a = *lat.nearest_node({5000, 3050, 60}), b = *lat.nearest_node({5120, 3050, 60});
  PlanWorkspace ws;
  const auto gp = ws.search(lat).run(a, b);
  ASSERT_TRUE(gp.found);
  // Around the wall (x 5050..5070, y 3000..3100 up to 100 m): longer than the straight 120 m.
  EXPECT_GT(gp.cost_m, 120.0);
  // Blocks read: those holding expanded nodes and their neighbours' blocks (each 32 m wide),
  // a few hundred of the lattice's 200 000.
  EXPECT_GT(lat.blocks_evaluated(), 0u);
  EXPECT_LT(lat.blocks_evaluated(), 400u);
  EXPECT_LT(lat.memory_bytes(), table_bytes + 400 * (4096 + 16));
  // Search state: pages touched only (4 KiB each), far below 18 bytes per node.
  EXPECT_LT(ws.memory_bytes(), std::size_t(200) << 20);
  EXPECT_LT(double(ws.memory_bytes()), 0.02 * 18.0 * lat.size());

  // Asked for an eager lattice, one this size is lazy all the same (kAutoLazyNodes).
  s.lazy = false;
  const Lattice auto_lazy(scene, s);
  ASSERT_GT(auto_lazy.size(), kAutoLazyNodes);
  EXPECT_EQ(auto_lazy.blocks_evaluated(), 0u);
  EXPECT_TRUE(auto_lazy.free(a));
  EXPECT_GT(auto_lazy.blocks_evaluated(), 0u);
}

// `helio plan --map FILE --queries FILE --summary-only`: one JSON object per line with the
// summary and no path; the lengths equal those printed with the path, and Dijkstra's.
TEST(BigMap, CliSummaryOnlyPrintsSummariesWithoutPaths) {
  const auto env = helio::test::make_big_map(BigMapKind::City, 40, 30, 20, 4);
  helio::test::TempDir dir("helio_bigmap_");
  std::ostringstream map;
  map << "voxel 40 30 20\n";
  for (int z = 0; z < 20; ++z)
    for (int y = 0; y < 30; ++y)
      for (int x = 0; x < 40; ++x)
        if (env->cell_occupied(x, y, z)) map << x << " " << y << " " << z << "\n";
  const auto map_file = dir.write("city.3dmap", map.str());
  const auto pts = free_cells(*env, 6, 21);
  std::ostringstream qs;
  auto cell = [&](std::uint32_t c) {
    std::ostringstream o;
    o << c % 40 << " " << c / 40 % 30 << " " << c / 1200;
    return o.str();
  };
  for (int q = 0; q < 3; ++q) qs << cell(pts[2 * q]) << " " << cell(pts[2 * q + 1]) << "\n";
  const auto q_file = dir.write("queries.txt", qs.str());
  const std::string args = "plan --map " + map_file.string() + " --queries " + q_file.string();
  const auto brief = helio::test::run_cli(args + " --summary-only");
  const auto full = helio::test::run_cli(args);
  ASSERT_TRUE(brief.exit_code == 0 || brief.exit_code == 1) << brief.err;
  std::istringstream bl(brief.out), fl(full.out);
  std::string b, f;
  int lines = 0;
  const std::size_t n = std::size_t(40) * 30 * 20;
  for (; std::getline(bl, b) && std::getline(fl, f); ++lines) {
    const auto jb = nlohmann::json::parse(b), jf = nlohmann::json::parse(f);
    EXPECT_FALSE(jb.contains("path"));
    EXPECT_TRUE(jf.contains("path"));
    ASSERT_TRUE(jb["summary"].contains("path_length_m"));
    EXPECT_EQ(jb["summary"]["path_length_m"], jf["summary"]["path_length_m"]);
    const auto d = planning::test::dijkstra(
        n, pts[2 * lines], [&](std::size_t u, auto&& relax) { voxel_edges(*env, u, relax); });
    if (jb["status"] == "found")
      EXPECT_NEAR(jb["summary"]["path_length_m"].get<double>(), d[pts[2 * lines + 1]], 1e-9);
    else
      EXPECT_FALSE(std::isfinite(d[pts[2 * lines + 1]]));
  }
  EXPECT_EQ(lines, 3);
}

// `helio plan --map FILE --queries FILE --planner jps`: the same lengths as astar, line by line;
// a non-geometric objective is refused with an error naming the planner and no output.
TEST(BigMap, CliPlannerJpsGivesAstarLengthsAndRefusesEnergy) {
  const auto env = helio::test::make_big_map(BigMapKind::Cave, 40, 30, 20, 6);
  helio::test::TempDir dir("helio_bigmap_jps_");
  std::ostringstream map;
  map << "voxel 40 30 20\n";
  for (int z = 0; z < 20; ++z)
    for (int y = 0; y < 30; ++y)
      for (int x = 0; x < 40; ++x)
        if (env->cell_occupied(x, y, z)) map << x << " " << y << " " << z << "\n";
  const auto map_file = dir.write("cave.3dmap", map.str());
  const auto pts = free_cells(*env, 16, 8);
  std::ostringstream qs;
  for (int q = 0; q < 8; ++q) {
    const auto a = pts[2 * q], b = pts[2 * q + 1];
    qs << a % 40 << " " << a / 40 % 30 << " " << a / 1200 << " " << b % 40 << " " << b / 40 % 30
       << " " << b / 1200 << "\n";
  }
  const auto q_file = dir.write("queries.txt", qs.str());
  const std::string args =
      "plan --map " + map_file.string() + " --queries " + q_file.string() + " --summary-only";
  const auto jps = helio::test::run_cli(args + " --planner jps");
  const auto astar = helio::test::run_cli(args + " --planner astar");
  EXPECT_EQ(jps.exit_code, astar.exit_code) << jps.err;
  std::istringstream jl(jps.out), al(astar.out);
  std::string j, a;
  int lines = 0, found = 0;
  for (; std::getline(jl, j) && std::getline(al, a); ++lines) {
    const auto jj = nlohmann::json::parse(j), ja = nlohmann::json::parse(a);
    EXPECT_EQ(jj["planner"], "jps");
    ASSERT_EQ(jj["status"], ja["status"]) << lines;
    if (ja["status"] != "found") continue;
    ++found;
    EXPECT_NEAR(jj["summary"]["path_length_m"].get<double>(),
                ja["summary"]["path_length_m"].get<double>(), 1e-9);
  }
  EXPECT_EQ(lines, 8);
  EXPECT_GT(found, 3);
  const auto refused = helio::test::run_cli(args + " --planner jps --objective energy");
  EXPECT_NE(refused.exit_code, 0);
  EXPECT_TRUE(refused.out.empty()) << refused.out;
  EXPECT_NE(refused.err.find("'jps'"), std::string::npos) << refused.err;
  EXPECT_NE(refused.err.find("energy"), std::string::npos) << refused.err;
}

}  // namespace
