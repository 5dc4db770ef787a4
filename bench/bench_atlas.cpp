// Shadow atlas benchmark driver on the Berlin Kreuzberg tile (results in docs/atlas.md):
//   per-slot construction at 1 m, 100 m high, sun at 15 deg elevation (all threads and one);
//   the naive baseline (one CGAL AABB ray test per cell) on a sample, extrapolated;
//   atlas point queries and exact point tests per second on one thread;
//   a whole day (2024-06-21) at 15-min slots built and written to disk.
// Usage: bench_atlas [BUNDLE_DIR]   (default: import the CityGML tile from HELIO_ASSETS_DIR)
#include "helio/mapping/bundle.hpp"
#include "helio/mapping/georeference.hpp"
#include "helio/mapping/importers.hpp"
#include "helio/mapping/units.hpp"
#include "helio/shadow/atlas.hpp"
#include "helio/shadow/exact_shadow.hpp"
#include "helio/shadow/time.hpp"

#include <tbb/global_control.h>
#include <tbb/info.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <numbers>
#include <random>
#include <string>
#include <vector>

namespace {

using helio::deg_to_rad;
using helio::shadow::AtlasGrid;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// CPU seconds used by the whole process (all threads): on a shared, loaded machine the wall
/// time overstates the cost, so both are printed.
double cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

Eigen::Vector3d sun_dir(double az_deg, double el_deg) {
  const double az = deg_to_rad(az_deg), el = deg_to_rad(el_deg);
  return {std::sin(az) * std::cos(el), std::cos(az) * std::cos(el), std::sin(el)};
}

struct City {
  helio::mapping::CityMesh mesh;
  helio::mapping::GeoPoint origin;
  Eigen::AlignedBox3d bbox;
  std::string id;
};

City load_city(int argc, char** argv) {
  City c;
  if (argc > 1) {
    auto b = helio::mapping::load_bundle(argv[1]);
    c.mesh = std::move(b.mesh);
    c.origin = b.metadata.origin;
    c.bbox = b.metadata.bbox;
    c.id = b.metadata.bundle_id;
    return c;
  }
  const std::filesystem::path gml =
      std::filesystem::path(HELIO_ASSETS_DIR) / "cities/berlin/kreuzberg_3910_5817.gml";
  auto model = helio::mapping::read_city_file(gml, {});
  c.origin = helio::mapping::default_origin(model, model.crs);
  const helio::mapping::Georeference geo(model.crs, c.origin);
  for (auto& b : model.buildings)
    for (auto& v : b.vertices) v = geo.to_local(v);
  c.mesh = helio::mapping::merge_buildings(model.buildings);
  for (const auto& v : c.mesh.vertices) c.bbox.extend(v);
  c.id = "berlin-kreuzberg-bench";
  return c;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  const City city = load_city(argc, argv);
  const int threads = tbb::info::default_concurrency();
  std::printf("city: %zu triangles, bbox %.0f x %.0f x %.0f m, %d threads\n",
              city.mesh.triangles.size(), city.bbox.sizes().x(), city.bbox.sizes().y(),
              city.bbox.sizes().z(), threads);

  helio::shadow::AtlasGridOptions opt;
  opt.resolution_m = 1.0;
  opt.top_m = 100;
  const AtlasGrid g = helio::shadow::make_grid(city.bbox, opt);
  const double cells = static_cast<double>(g.columns()) * g.nz;
  std::printf("grid: %u x %u x %u = %.1f M cells at %.1f m\n", g.nx, g.ny, g.nz, cells / 1e6,
              g.resolution_m);
  const helio::shadow::ShadowRasterizer raster(city.mesh, g);
  std::printf("closed buildings: %zu of %zu\n", raster.closed_buildings(), raster.buildings());

  // 1. Per-slot construction, sun at 15 deg elevation, several azimuths.
  double slot_ms_all = 0;
  for (const double az : {135.0, 180.0, 240.0}) {
    const Eigen::Vector3d s = sun_dir(az, 15);
    std::vector<double> t_all, t_one, c_one;
    helio::shadow::SlotShadow slot;
    for (int r = 0; r < 7; ++r) {
      const auto t0 = Clock::now();
      slot = raster.compute(s);
      t_all.push_back(seconds_since(t0) * 1e3);
    }
    {
      tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
      for (int r = 0; r < 5; ++r) {
        const auto t0 = Clock::now();
        const double c0 = cpu_s();
        slot = raster.compute(s);
        t_one.push_back(seconds_since(t0) * 1e3);
        c_one.push_back((cpu_s() - c0) * 1e3);
      }
    }
    std::printf(
        "slot az %3.0f el 15: wall %.1f ms (%d threads); 1 thread: wall %.1f ms, cpu "
        "%.1f ms; %zu ranges, %.1f%% of cells shaded\n",
        az, median(t_all), threads, median(t_one), median(c_one), slot.ranges.size(),
        100.0 * static_cast<double>(slot.shaded_cells()) / cells);
    if (az == 135.0) slot_ms_all = median(t_all);
  }

  // 2. Naive baseline: one exact ray test per cell, on a random sample, extrapolated.
  const helio::shadow::ExactShadow exact(city.mesh);
  const Eigen::Vector3d s15 = sun_dir(135, 15);
  std::mt19937_64 rng(1);
  std::uniform_int_distribution<std::uint32_t> X(0, g.nx - 1), Y(0, g.ny - 1), Z(0, g.nz - 1);
  std::vector<Eigen::Vector3d> sample(400000);
  for (auto& p : sample) p = g.cell_centre(X(rng), Y(rng), Z(rng));
  double exact_one_s;
  {
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    const auto t0 = Clock::now();
    const double c0 = cpu_s();
    std::size_t shaded = 0;
    for (const auto& p : sample) shaded += exact.shaded(p, s15);
    exact_one_s = seconds_since(t0);
    const double cpu = cpu_s() - c0;
    std::printf("exact point tests (1 thread): wall %.2f M/s, cpu %.2f M/s (%zu of %zu shaded)\n",
                sample.size() / exact_one_s / 1e6, sample.size() / cpu / 1e6, shaded,
                sample.size());
  }
  const auto t0 = Clock::now();
  const auto batch = exact.shaded_batch(sample, s15);
  const double exact_all_s = seconds_since(t0);
  const double naive_ms = cells / sample.size() * exact_all_s * 1e3;
  std::printf(
      "naive per-cell baseline: %.2f M tests/s (%d threads) -> %.0f ms per slot "
      "extrapolated; atlas speed-up %.0fx\n",
      sample.size() / exact_all_s / 1e6, threads, naive_ms, naive_ms / slot_ms_all);
  (void)batch;

  // 3. A whole day at 15-minute slots, built and written to disk; then point queries.
  const std::filesystem::path file = std::filesystem::temp_directory_path() / "bench_berlin.atlas";
  {
    const auto t1 = Clock::now();
    const double c1 = cpu_s();
    const auto slots = helio::shadow::daylight_slots(
        city.origin, helio::shadow::parse_iso8601("2024-06-21T00:00:00Z"),
        helio::shadow::parse_iso8601("2024-06-21T23:59:59Z"), 900);
    const auto data =
        helio::shadow::build_atlas(city.mesh, city.id, city.origin, city.bbox, slots, opt, 900);
    const double build_s = seconds_since(t1);
    helio::shadow::write_atlas(data, file);
    const double total_s = seconds_since(t1);
    const double total_cpu = cpu_s() - c1;
    std::printf(
        "whole day 2024-06-21, 15 min: %zu daylight slots, build %.2f s, build+write "
        "%.2f s wall (%.2f s cpu, all threads), file %.1f MB\n",
        slots.size(), build_s, total_s, total_cpu,
        static_cast<double>(std::filesystem::file_size(file)) / 1e6);
  }
  const auto t2 = Clock::now();
  const auto atlas = helio::shadow::Atlas::open(file, city.id);
  std::printf("open + verify (SHA-256, every offset): %.0f ms\n", seconds_since(t2) * 1e3);
  {
    std::uniform_real_distribution<double> U(0, 1);
    std::vector<Eigen::Vector3d> pts(1 << 20);
    for (auto& p : pts) {
      p = {g.x_min_m + U(rng) * (g.x_max_m() - g.x_min_m),
           g.y_min_m + U(rng) * (g.y_max_m() - g.y_min_m), g.z0_m + U(rng) * 60};
    }
    std::size_t shaded = 0;
    const std::size_t rounds = 16;
    const std::size_t nslots = atlas.slot_count();
    // Points sorted by column, as a planner's or a path's queries are (spatially coherent);
    // one slot per round.
    std::sort(pts.begin(), pts.end(), [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
      return std::floor(a.y() - g.y_min_m) * g.nx + (a.x() - g.x_min_m) <
             std::floor(b.y() - g.y_min_m) * g.nx + (b.x() - g.x_min_m);
    });
    const auto t3 = Clock::now();
    const double c3 = cpu_s();
    for (std::size_t r = 0; r < rounds; ++r) {
      const std::size_t slot = (r * 7) % nslots;
      for (std::size_t i = 0; i < pts.size(); ++i) {
        shaded += atlas.lookup(pts[i], slot) == helio::shadow::Light::kShaded;
      }
    }
    const double q = seconds_since(t3), qc = cpu_s() - c3;
    std::printf(
        "atlas point queries (1 thread, coherent): wall %.1f M/s, cpu %.1f M/s (%zu "
        "shaded)\n",
        rounds * pts.size() / q / 1e6, rounds * pts.size() / qc / 1e6, shaded);
    std::shuffle(pts.begin(), pts.end(), rng);
    const auto t4 = Clock::now();
    const double c4 = cpu_s();
    for (std::size_t r = 0; r < rounds; ++r) {
      const std::size_t slot = (r * 7) % nslots;
      for (std::size_t i = 0; i < pts.size(); ++i) {
        shaded += atlas.lookup(pts[i], slot) == helio::shadow::Light::kShaded;
      }
    }
    std::printf("atlas point queries (1 thread, random order): wall %.1f M/s, cpu %.1f M/s\n",
                rounds * pts.size() / seconds_since(t4) / 1e6,
                rounds * pts.size() / (cpu_s() - c4) / 1e6);
  }
  std::filesystem::remove(file);
  return 0;
}
