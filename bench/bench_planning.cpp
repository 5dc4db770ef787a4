// Planner benchmarks: A* node expansions per second (queues, canonical pruning) and the
// energy- and time-optimal planners on a large city-like lattice (500 x 170 x 40 nodes at 2 m,
// random prisms). Results: docs/planning.md.
#include "helio/planning/astar.hpp"
#include "helio/planning/energy_planners.hpp"
#include "helio/planning/prism_scene.hpp"

#include <benchmark/benchmark.h>

#include <memory>
#include <random>

using namespace helio::planning;

namespace {

struct City {
  std::unique_ptr<PrismScene> env;
  std::unique_ptr<Lattice> lat;
  std::uint32_t s = 0, g = 0;
};

const City& city() {
  static const City c = [] {
    City out;
    PrismSceneConfig cfg;
    cfg.bounds = Eigen::AlignedBox3d(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1000, 340, 140));
    std::mt19937 rng(42);
    std::uniform_real_distribution<double> ux(30, 960), uy(0, 300), us(15, 40), uh(30, 130);
    for (int i = 0; i < 120; ++i) {
      const double x = ux(rng), y = uy(rng), w = us(rng), d = us(rng), h = uh(rng);
      cfg.prisms.emplace_back(Eigen::Vector3d(x, y, 0), Eigen::Vector3d(x + w, y + d, h));
    }
    cfg.sun_point = Eigen::Vector3d(250, 800, 1800);
    out.env = std::make_unique<PrismScene>(cfg);
    LatticeSpec spec;
    spec.resolution_m = 2;
    spec.z_min_m = 40;
    spec.z_max_m = 40 + 39 * 2;
    out.lat = std::make_unique<Lattice>(*out.env, spec);
    out.s = *out.lat->nearest_node({5, 170, 40});
    out.g = *out.lat->nearest_node({995, 170, 40});
    return out;
  }();
  return c;
}

void BM_AStar(benchmark::State& state, QueueKind kind, double weight, bool canonical) {
  const auto& c = city();
  ShortestPathSearch sp(*c.lat);
  std::size_t expanded = 0, generated = 0;
  for (auto _ : state) {
    const auto p = sp.run(c.s, c.g, kind, SIZE_MAX, weight, canonical);
    benchmark::DoNotOptimize(p.cost_m);
    expanded += p.expanded;
    generated += p.generated;
  }
  state.counters["expansions_per_s"] =
      benchmark::Counter(double(expanded), benchmark::Counter::kIsRate);
  state.counters["successors_per_expansion"] = double(generated) / double(expanded);
  state.counters["nodes"] = double(c.lat->size());
}

void BM_EnergyOptimal(benchmark::State& state) {
  const auto& c = city();
  EnergySearchConfig cfg;
  std::size_t labels = 0;
  for (auto _ : state) {
    const auto p = energy_optimal(*c.lat, *c.env, c.s, c.g, cfg);
    benchmark::DoNotOptimize(p.battery_j);
    labels += p.expanded;
  }
  state.counters["expanded_per_s"] =
      benchmark::Counter(double(labels), benchmark::Counter::kIsRate);
}

void BM_TimeOptimal(benchmark::State& state) {
  const auto& c = city();
  EnergySearchConfig cfg;
  std::size_t labels = 0;
  for (auto _ : state) {
    const auto p = time_optimal(*c.lat, *c.env, c.s, c.g, cfg);
    benchmark::DoNotOptimize(p.battery_j);
    labels += p.expanded;
  }
  state.counters["expanded_per_s"] =
      benchmark::Counter(double(labels), benchmark::Counter::kIsRate);
}

}  // namespace

// Default (bucket queue, canonical pruning), then each change on its own, then the baselines.
BENCHMARK_CAPTURE(BM_AStar, bucket, QueueKind::Bucket, 1.0, true)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_AStar, bucket_unpruned, QueueKind::Bucket, 1.0, false)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_AStar, binary_heap, QueueKind::BinaryHeap, 1.0, true)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_AStar, binary_heap_unpruned, QueueKind::BinaryHeap, 1.0, false)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_AStar, radix_unpruned, QueueKind::Radix, 1.0, false)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_AStar, dijkstra_bucket, QueueKind::Bucket, 0.0, true)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_AStar, dijkstra_heap_unpruned, QueueKind::BinaryHeap, 0.0, false)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EnergyOptimal)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_TimeOptimal)->Unit(benchmark::kMillisecond)->Iterations(1);

BENCHMARK_MAIN();
