// Avoidance benchmarks (docs/avoidance.md): perception frames per second on 20,000-point
// clouds (one thread; target >= 50/s), one sensor frame on the Berlin tile, and the closed
// loop's speed against real time on berlin_dynamic.json (target >= 50x).
#include "helio/app/world.hpp"
#include "helio/avoidance/perception.hpp"
#include "helio/avoidance/sensor.hpp"
#include "helio/avoidance/simulator.hpp"
#include "helio/planning/prism_scene.hpp"

#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>
#include <numbers>
#include <random>

namespace {

using namespace helio::avoidance;

/// 20,000 points: a building wall and roof on the known map (half the points), six unknown
/// spheres (the rest), 3 cm noise.
pcl::PointCloud<pcl::PointXYZ> cloud_20k() {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n(0, 0.03);
  std::uniform_real_distribution<double> u(0, 1);
  pcl::PointCloud<pcl::PointXYZ> c;
  for (int i = 0; i < 10000; ++i) {
    if (i % 2)
      c.push_back(pcl::PointXYZ(float(40 + n(rng)), float(-30 + 60 * u(rng)), float(60 * u(rng))));
    else
      c.push_back(
          pcl::PointXYZ(float(40 + 20 * u(rng)), float(-30 + 60 * u(rng)), float(60 + n(rng))));
  }
  for (int k = 0; k < 6; ++k) {
    const Eigen::Vector3d centre(15 + 3 * k, -25 + 10 * k, 50 + (k % 3));
    for (int i = 0; i < 10000 / 6 + (k < 10000 % 6); ++i) {
      const double z = 2 * u(rng) - 1, a = 2 * std::numbers::pi * u(rng), r = std::sqrt(1 - z * z);
      const Eigen::Vector3d p =
          centre + (2.0 + n(rng)) * Eigen::Vector3d(r * std::cos(a), r * std::sin(a), z);
      c.push_back(pcl::PointXYZ(float(p.x()), float(p.y()), float(p.z())));
    }
  }
  return c;
}

void BM_Perception20k(benchmark::State& state) {
  helio::planning::PrismSceneConfig cfg;
  cfg.bounds = Eigen::AlignedBox3d(Eigen::Vector3d(-100, -100, 0), Eigen::Vector3d(100, 100, 150));
  cfg.prisms.push_back(
      Eigen::AlignedBox3d(Eigen::Vector3d(40, -30, 0), Eigen::Vector3d(60, 30, 60)));
  const helio::planning::PrismScene map(cfg);
  const auto cloud = cloud_20k();
  PerceptionParams p;
  Tracker tracker(p);
  double t = 0;
  std::size_t clusters = 0;
  for (auto _ : state) {
    auto cs = extract_clusters(cloud, state.range(0) ? &map : nullptr, p);
    correct_for_viewpoint(cs, Eigen::Vector3d(0, 0, 50));
    tracker.update(cs, t += 0.1);
    clusters = cs.size();
  }
  state.counters["frames_per_s"] =
      benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["points"] = double(cloud.size());
  state.counters["clusters"] = double(clusters);
}
BENCHMARK(BM_Perception20k)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);

struct Berlin {
  DynamicScenario sc;
  helio::planning::ScenarioWorld world;
  Berlin()
      : sc(load_dynamic_scenario(HELIO_ASSETS_DIR "/scenarios/berlin_dynamic.json")),
        world(helio::app::load_world(sc.mission)) {}
};
Berlin& berlin() {
  static Berlin b;
  return b;
}

void BM_SensorFrameBerlin(benchmark::State& state) {
  auto& b = berlin();
  auto caster = std::make_shared<MeshCaster>(b.world.bundle->mesh, b.world.env->bounds().min().z());
  RangeSensor sensor(b.sc.sensor, caster, 1);
  double t = 0;
  std::size_t points = 0;
  for (auto _ : state) {
    // Along the first part of the Berlin route (between buildings at 30 m).
    const auto f = sensor.scan(Eigen::Vector3d(-470 + std::fmod(t * 12, 100), -150, 30), 0.3,
                               b.sc.obstacles, t);
    points = f.cloud.size();
    t += 0.1;
  }
  state.counters["frames_per_s"] =
      benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["rays"] = double(b.sc.sensor.h_rays * b.sc.sensor.v_rays);
  state.counters["points"] = double(points);
}
BENCHMARK(BM_SensorFrameBerlin)->Unit(benchmark::kMicrosecond);

void BM_SimulateBerlin(benchmark::State& state) {
  auto& b = berlin();
  const SimMode mode = static_cast<SimMode>(state.range(0));
  double sim = 0, wall = 0, plan = 0;
  for (auto _ : state) {
    const SimResult r = simulate(b.sc, b.world, mode);
    sim += r.time_s;
    wall += r.wall_time_s;
    plan += r.plan_time_s;
  }
  state.SetLabel(to_string(mode));
  state.counters["realtime_factor"] = wall > 0 ? sim / wall : 0;  // closed loop, plan excluded
  state.counters["realtime_factor_with_plan"] = sim / (wall + plan);
  state.counters["sim_s"] = sim / double(state.iterations());
}
BENCHMARK(BM_SimulateBerlin)
    ->Arg(int(SimMode::Hybrid))
    ->Arg(int(SimMode::Reactive))
    ->Iterations(2)
    ->Unit(benchmark::kSecond);

}  // namespace

BENCHMARK_MAIN();
