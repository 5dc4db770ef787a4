// Batches of shortest-path queries on voxel maps of the MovingAI 3D benchmark's size (896 x 390
// x 255 cells, 1 m): a city-like map (boxes on the ground) and a cave-like one (thresholded
// smooth noise), both from tests/app/big_map_gen.hpp. For each: a few hundred random solvable
// queries (start and goal in the same 26-connected component), run in the same process
//   1. plan() with a reused PlanWorkspace, planner astar (bucket queue, canonical pruning),
//      on an eager lattice (built once, part of the one-time map load);
//   2. the same on a lazy lattice made for the batch: block evaluation counts per query;
//   3. the plain binary-heap A* (QueueKind::BinaryHeap, no pruning) on a reused search;
//   4. plan() with no workspace (a fresh search per query, its pages mapped on touch);
//   5. "before" (the code before this benchmark): every query paid the dense search arrays'
//      allocation and zeroing (18 bytes per node); measured on a few queries;
//   6. Jump Point Search (planning/src/jps.cpp): plan() with planner jps, and the bare search
//      (JumpPointSearch reused), on the eager lattice, lengths checked against run 1.
// Prints mean search ms, mean per-query ms (the whole plan() call: endpoint checks, search,
// path evaluation), map bytes per cell (environment + lattice) and peak RSS.
// Usage: bench_bigmap [--queries N] [--nx X --ny Y --nz Z] [--kind city|cave|both]
//   [--runs all|core] (core: runs 1, 6 and 3 only, interleaved query by query)
//   [--jps-slack CELLS] (the bare JPS run's f slack, default 0 as planner jps)
// Results: docs/performance.md, "Big voxel maps (bench/bench_bigmap.cpp)".
#include "app/big_map_gen.hpp"
#include "helio/planning/astar.hpp"
#include "helio/planning/jps.hpp"
#include "helio/planning/plan.hpp"
#include "helio/planning/plan_workspace.hpp"

#include <sys/resource.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

using namespace helio;
using namespace helio::planning;

namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

double peak_rss_mib() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_maxrss) / 1024.0;
}

/// Random node pairs in the 26-connected component of a random free node (one covering at
/// least a tenth of the lattice), found by a breadth-first flood over move_mask.
std::vector<std::pair<std::uint32_t, std::uint32_t>> solvable_pairs(const Lattice& lat, int count,
                                                                    std::uint64_t seed) {
  std::vector<bool> in(lat.size());
  std::uint64_t st = seed;
  for (int attempt = 0; attempt < 50; ++attempt) {
    const std::uint32_t s0 = std::uint32_t(test::splitmix64(st) % lat.size());
    if (!lat.free(s0)) continue;
    std::fill(in.begin(), in.end(), false);
    std::vector<std::uint32_t> frontier{s0};
    in[s0] = true;
    std::size_t reached = 1;
    while (!frontier.empty()) {
      const std::uint32_t u = frontier.back();
      frontier.pop_back();
      for (std::uint32_t m = lat.move_mask(u); m; m &= m - 1) {
        const auto v = std::uint32_t(std::int64_t(u) + lat.offset(std::countr_zero(m)));
        if (!in[v]) {
          in[v] = true;
          ++reached;
          frontier.push_back(v);
        }
      }
    }
    if (reached < lat.size() / 10) continue;
    std::vector<std::pair<std::uint32_t, std::uint32_t>> out;
    auto pick = [&] {
      for (;;) {
        const auto v = std::uint32_t(test::splitmix64(st) % lat.size());
        if (in[v]) return v;
      }
    };
    while (int(out.size()) < count) out.emplace_back(pick(), pick());
    return out;
  }
  std::fprintf(stderr, "bench_bigmap: no large component found\n");
  std::exit(1);
}

PlanRequest base_request(const shadow::Environment& env, const char* planner = "astar") {
  PlanRequest r;  // as `helio plan --map` sets it up (app/cli/cmd_plan.cpp run_quick)
  r.objective = Objective::Length;
  r.planner = planner;
  r.resolution_m = 1;
  r.vehicle.z_min_m = env.bounds().min().z() + 0.5;
  r.vehicle.z_max_m = env.bounds().max().z() - 0.5;
  return r;
}

struct Stats {
  double search_ms = 0, query_ms = 0, max_query_ms = 0;
  std::size_t expanded = 0, n = 0, scanned = 0;
  void add(double search, double query, std::size_t exp, std::size_t scan = 0) {
    scanned += scan;
    search_ms += search;
    query_ms += query;
    max_query_ms = std::max(max_query_ms, query);
    expanded += exp;
    ++n;
  }
  void print(const char* what) const {
    std::printf(
        "  %-44s mean search %8.2f ms  mean per query %8.2f ms  max %8.1f ms  "
        "mean expanded %9.0f\n",
        what, search_ms / double(n), query_ms / double(n), max_query_ms,
        double(expanded) / double(n));
    if (scanned)
      std::printf("    mean nodes scanned by jumps: %.0f\n", double(scanned) / double(n));
  }
};

/// plan() over the pairs; lengths[i] gets each path's length (m), compared across runs.
Stats run_plan(const shadow::Environment& env, const Lattice& lat,
               const std::vector<std::pair<std::uint32_t, std::uint32_t>>& pairs, PlanWorkspace* ws,
               std::vector<double>& lengths, int& failures, const char* planner = "astar") {
  Stats st;
  PlanRequest req = base_request(env, planner);
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    req.start = lat.position(pairs[i].first);
    req.goal = lat.position(pairs[i].second);
    const auto t0 = std::chrono::steady_clock::now();
    const PlanResult r = ws ? plan(env, lat, req, *ws) : plan(env, lat, req);
    st.add(r.planning_time_ms, ms_since(t0), r.nodes_expanded);
    if (r.status != PlanStatus::Found) ++failures;
    if (lengths.size() <= i)
      lengths.push_back(r.metrics.path_length_m);
    else if (std::abs(lengths[i] - r.metrics.path_length_m) > 1e-6)
      ++failures;
  }
  return st;
}

/// The baseline: binary-heap A* without pruning, reused search; its lattice costs checked
/// against the path lengths of the first run (a path's length is its lattice cost).
Stats run_heap(const Lattice& lat,
               const std::vector<std::pair<std::uint32_t, std::uint32_t>>& pairs,
               const std::vector<double>& lengths, int& failures) {
  Stats st;
  ShortestPathSearch sp(lat);
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto gp =
        sp.run(pairs[i].first, pairs[i].second, QueueKind::BinaryHeap, SIZE_MAX, 1.0, false);
    const double ms = ms_since(t0);
    st.add(ms, ms, gp.expanded);
    if (!gp.found || std::abs(gp.cost_m - lengths[i]) > 1e-6 * std::max(1.0, lengths[i]))
      ++failures;
  }
  return st;
}

/// JPS on a reused JumpPointSearch; lengths checked against the first run, every path walked
/// over the lattice's allowed moves (outside the timing).
Stats run_jps(const Lattice& lat, const std::vector<std::pair<std::uint32_t, std::uint32_t>>& pairs,
              const std::vector<double>& lengths, int& failures, double slack) {
  Stats st;
  JumpPointSearch jps(lat, slack);
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto gp = jps.run(pairs[i].first, pairs[i].second);
    const double ms = ms_since(t0);
    st.add(ms, ms, gp.expanded, gp.generated);
    if (!gp.found || std::abs(gp.cost_m - lengths[i]) > 1e-6 * std::max(1.0, lengths[i]))
      ++failures;
    for (std::size_t k = 1; gp.found && k < gp.nodes.size(); ++k) {
      const Eigen::Vector3i d = lat.coords(gp.nodes[k]) - lat.coords(gp.nodes[k - 1]);
      const int b = (d.z() + 1) * 9 + (d.y() + 1) * 3 + d.x() + 1;
      if (d.cwiseAbs().maxCoeff() != 1 ||
          !((lat.move_mask(gp.nodes[k - 1]) >> (b < 13 ? b : b - 1)) & 1u)) {
        ++failures;
        break;
      }
    }
  }
  return st;
}

/// Runs 1, 6 and 3 query by query (astar with a reused workspace, jps via plan(), jps bare,
/// binary-heap A*), so that the load of a shared machine weighs on every row alike.
void run_interleaved(const shadow::Environment& env, const Lattice& lat,
                     const std::vector<std::pair<std::uint32_t, std::uint32_t>>& pairs,
                     int& failures, double slack) {
  Stats astar, jps_plan, jps_bare, heap;
  PlanWorkspace ws;
  JumpPointSearch jps(lat, slack);
  ShortestPathSearch sp(lat);
  PlanRequest ra = base_request(env, "astar"), rj = base_request(env, "jps");
  for (const auto& [s, g] : pairs) {
    ra.start = rj.start = lat.position(s);
    ra.goal = rj.goal = lat.position(g);
    auto t0 = std::chrono::steady_clock::now();
    const PlanResult a = plan(env, lat, ra, ws);
    astar.add(a.planning_time_ms, ms_since(t0), a.nodes_expanded);
    t0 = std::chrono::steady_clock::now();
    const PlanResult j = plan(env, lat, rj);
    jps_plan.add(j.planning_time_ms, ms_since(t0), j.nodes_expanded);
    t0 = std::chrono::steady_clock::now();
    const GridPath jb = jps.run(s, g);
    const double jb_ms = ms_since(t0);
    jps_bare.add(jb_ms, jb_ms, jb.expanded, jb.generated);
    t0 = std::chrono::steady_clock::now();
    const GridPath h = sp.run(s, g, QueueKind::BinaryHeap, SIZE_MAX, 1.0, false);
    const double h_ms = ms_since(t0);
    heap.add(h_ms, h_ms, h.expanded);
    const double len = a.metrics.path_length_m, tol = 1e-6 * std::max(1.0, len);
    if (a.status != PlanStatus::Found || j.status != PlanStatus::Found || !jb.found || !h.found ||
        std::abs(j.metrics.path_length_m - len) > tol || std::abs(jb.cost_m - len) > tol ||
        std::abs(h.cost_m - len) > tol)
      ++failures;
  }
  astar.print("astar, reused PlanWorkspace, eager");
  jps_plan.print("jps via plan(), eager");
  jps_bare.print("jps, bare search (JumpPointSearch reused)");
  heap.print("plain A*: binary heap, no pruning, reused");
}

/// What every query cost before: the search's four dense arrays allocated and zeroed.
double before_overhead_ms(std::size_t nodes, int reps) {
  double total = 0;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<std::array<std::uint32_t, 3>> counts(nodes);
    std::vector<std::uint32_t> dirs(nodes, 0);
    std::vector<std::uint8_t> state(nodes, 0), parent(nodes, 0);
    counts[nodes / 2][0] = dirs[nodes / 3] + state[nodes / 4] + parent[nodes / 5];
    total += ms_since(t0);
  }
  return total / reps;
}

void run_kind(test::BigMapKind kind, int nx, int ny, int nz, int nq, bool all_runs, double slack) {
  const char* name = kind == test::BigMapKind::City ? "city" : "cave";
  const auto t0 = std::chrono::steady_clock::now();
  const auto env = test::make_big_map(kind, nx, ny, nz, 20261222);
  const double gen_ms = ms_since(t0);
  const auto t1 = std::chrono::steady_clock::now();
  const PlanRequest base = base_request(*env);
  const Lattice lat(*env, lattice_spec_for(base));
  const double lat_ms = ms_since(t1);
  const double cells = double(nx) * ny * nz;
  std::printf(
      "%s map %d x %d x %d: %zu occupied cells (%.1f %%), generated in %.0f ms, eager "
      "lattice (%u nodes) in %.0f ms\n",
      name, nx, ny, nz, env->occupied_cells(), 100.0 * double(env->occupied_cells()) / cells,
      gen_ms, lat.size(), lat_ms);
  std::printf(
      "  map memory: environment %.3f + lattice %.3f = %.3f bytes per cell "
      "(%zu of %zu blocks stored)\n",
      double(env->memory_bytes()) / cells, double(lat.memory_bytes()) / cells,
      double(env->memory_bytes() + lat.memory_bytes()) / cells, lat.blocks_stored(),
      lat.blocks_total());
  const auto pairs = solvable_pairs(lat, nq, 7);
  std::vector<double> lengths;
  int fail = 0;
  if (!all_runs) {
    run_interleaved(*env, lat, pairs, fail, slack);
    std::printf("  answers differing between runs or not found: %d\n", fail);
    std::printf("  peak RSS (map generation and the flood for the queries included): %.0f MiB\n",
                peak_rss_mib());
    return;
  }
  PlanWorkspace ws;
  run_plan(*env, lat, pairs, &ws, lengths, fail).print("astar, reused PlanWorkspace, eager");
  std::printf("    search state resident after the batch: %.1f MiB\n",
              double(ws.memory_bytes()) / (1 << 20));
  run_plan(*env, lat, pairs, nullptr, lengths, fail, "jps").print("jps via plan(), eager");
  run_jps(lat, pairs, lengths, fail, slack).print("jps, bare search (JumpPointSearch reused)");
  run_heap(lat, pairs, lengths, fail).print("plain A*: binary heap, no pruning, reused");
  if (all_runs) {
    LatticeSpec lazy_spec = lattice_spec_for(base);
    lazy_spec.lazy = true;
    const auto t2 = std::chrono::steady_clock::now();
    const Lattice lazy(*env, lazy_spec);
    const double make_ms = ms_since(t2);
    PlanWorkspace lws;
    run_plan(*env, lazy, pairs, &lws, lengths, fail)
        .print("astar, reused PlanWorkspace, lazy lattice");
    std::printf(
        "    lazy lattice: made in %.3f ms; after the batch %zu of %zu blocks evaluated, "
        "%.3f bytes per cell\n",
        make_ms, lazy.blocks_evaluated(), lazy.blocks_total(), double(lazy.memory_bytes()) / cells);
  }
  if (all_runs) {
    std::vector<double> l2 = lengths;
    const auto few =
        std::vector(pairs.begin(), pairs.begin() + std::min<std::size_t>(40, pairs.size()));
    run_plan(*env, lat, few, nullptr, l2, fail).print("astar, no workspace (first 40 queries)");
  }
  std::printf("  answers differing between runs or not found: %d\n", fail);
  // Before the emulation below, which maps 18 bytes per node on purpose.
  std::printf(
      "  peak RSS so far (map generation and the flood for the queries included): "
      "%.0f MiB\n",
      peak_rss_mib());
  if (all_runs)
    std::printf("  before (dense search arrays zeroed per query): + %.1f ms per query\n",
                before_overhead_ms(lat.size(), 3));
}

}  // namespace

int main(int argc, char** argv) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // progress visible when redirected
  int nx = 896, ny = 390, nz = 255, nq = 300;
  std::string kind = "both", runs = "all";
  double slack = 0.0;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    const int v = std::atoi(argv[i + 1]);
    if (a == "--queries")
      nq = v;
    else if (a == "--nx")
      nx = v;
    else if (a == "--ny")
      ny = v;
    else if (a == "--nz")
      nz = v;
    else if (a == "--kind")
      kind = argv[i + 1];
    else if (a == "--jps-slack")
      slack = std::atof(argv[i + 1]);
    else if (a == "--runs")
      runs = argv[i + 1];
    else {
      std::fprintf(stderr, "bench_bigmap: unknown option %s\n", a.c_str());
      return 2;
    }
  }
  if (runs != "all" && runs != "core") {
    std::fprintf(stderr, "bench_bigmap: --runs must be all or core, not %s\n", runs.c_str());
    return 2;
  }
  const bool all_runs = runs == "all";
  if (kind == "city" || kind == "both")
    run_kind(test::BigMapKind::City, nx, ny, nz, nq, all_runs, slack);
  if (kind == "cave" || kind == "both")
    run_kind(test::BigMapKind::Cave, nx, ny, nz, nq, all_runs, slack);
  return 0;
}
