// Shadow atlas benchmark driver on the Berlin Kreuzberg tile (results in docs/atlas.md):
//   per-slot construction at 1 m, 100 m high, sun at 15 deg elevation (all threads and one);
//   the naive baseline (one CGAL AABB ray test per cell) on a sample, extrapolated;
//   atlas point queries and exact point tests per second on one thread;
//   a whole day (2024-06-21) at 15-min slots built and written to disk.
// Usage: bench_atlas [BUNDLE_DIR]   (default: import the CityGML tile from HELIO_ASSETS_DIR)
//
// City mode (file format v1 vs v2, docs/performance.md "Atlas file format"):
//   bench_atlas --city CITY [--tiles ID,ID,...] [--query-tiles ID,ID,...] [benchmark flags]
// builds every tile's (or the listed tiles') atlas for the daylight slots of 2024-06-21 at
// 15 min and 1 m, the extent the tile's square; prints per tile the bytes of format version 1
// (computed from its layout: 256 + 48 S + 4 S (C + 1) + 4 R + 32) and of version 2 (the file
// written), per column and slot; then point queries on the query tiles (Google Benchmark):
// version 2 through Atlas::lookup on the written, page-cached file, version 1 by its lookup
// loop over the same slots' column offsets and ranges in memory.
#include "helio/mapping/bundle.hpp"
#include "helio/mapping/city.hpp"
#include "helio/mapping/georeference.hpp"
#include "helio/mapping/importers.hpp"
#include "helio/mapping/units.hpp"
#include "helio/shadow/atlas.hpp"
#include "helio/shadow/exact_shadow.hpp"
#include "helio/shadow/time.hpp"

#include <benchmark/benchmark.h>
#include <tbb/global_control.h>
#include <tbb/info.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <memory>
#include <numbers>
#include <optional>
#include <random>
#include <sstream>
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

/// 1. Per-slot construction, sun at 15 deg elevation, several azimuths, on all threads and on
/// one. Returns the all-threads median at azimuth 135 deg (the naive baseline's reference).
double bench_slots(const helio::shadow::ShadowRasterizer& raster, double cells, int threads) {
  constexpr int kRunsAll = 7, kRunsOne = 5;
  double slot_ms_all = 0;
  for (const double az : {135.0, 180.0, 240.0}) {
    const Eigen::Vector3d s = sun_dir(az, 15);
    std::vector<double> t_all, t_one, c_one;
    helio::shadow::SlotShadow slot;
    for (int r = 0; r < kRunsAll; ++r) {
      const auto t0 = Clock::now();
      slot = raster.compute(s);
      t_all.push_back(seconds_since(t0) * 1e3);
    }
    {
      tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
      for (int r = 0; r < kRunsOne; ++r) {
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
  return slot_ms_all;
}

/// 2. Naive baseline: one exact ray test per cell, on a random sample, extrapolated to the
/// whole grid and compared with the atlas slot time `slot_ms_all`.
void bench_naive(const City& city, const AtlasGrid& g, double cells, int threads,
                 double slot_ms_all, std::mt19937_64& rng) {
  constexpr std::size_t kSample = 400000;
  const helio::shadow::ExactShadow exact(city.mesh);
  const Eigen::Vector3d s15 = sun_dir(135, 15);
  std::uniform_int_distribution<std::uint32_t> X(0, g.nx - 1), Y(0, g.ny - 1), Z(0, g.nz - 1);
  std::vector<Eigen::Vector3d> sample(kSample);
  for (auto& p : sample) p = g.cell_centre(X(rng), Y(rng), Z(rng));
  {
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    const auto t0 = Clock::now();
    const double c0 = cpu_s();
    std::size_t shaded = 0;
    for (const auto& p : sample) shaded += exact.shaded(p, s15);
    const double exact_one_s = seconds_since(t0);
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
}

/// 3. A whole day (2024-06-21) at 15-minute slots, built and written to `file`.
void bench_whole_day(const City& city, const helio::shadow::AtlasGridOptions& opt,
                     const std::filesystem::path& file) {
  constexpr double kStepS = 900;
  const auto t1 = Clock::now();
  const double c1 = cpu_s();
  const auto slots = helio::shadow::daylight_slots(
      city.origin, helio::shadow::parse_iso8601("2024-06-21T00:00:00Z"),
      helio::shadow::parse_iso8601("2024-06-21T23:59:59Z"), kStepS);
  const auto data =
      helio::shadow::build_atlas(city.mesh, city.id, city.origin, city.bbox, slots, opt, kStepS);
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

/// Queries every point in `rounds` rounds, one slot per round; returns the shaded count and
/// prints the rate as `label`.
std::size_t query_rounds(const helio::shadow::Atlas& atlas, const std::vector<Eigen::Vector3d>& pts,
                         const char* label) {
  constexpr std::size_t kRounds = 16, kSlotStride = 7;
  const std::size_t nslots = atlas.slot_count();
  std::size_t shaded = 0;
  const auto t0 = Clock::now();
  const double c0 = cpu_s();
  for (std::size_t r = 0; r < kRounds; ++r) {
    const std::size_t slot = (r * kSlotStride) % nslots;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      shaded += atlas.lookup(pts[i], slot) == helio::shadow::Light::kShaded;
    }
  }
  const double q = seconds_since(t0), qc = cpu_s() - c0;
  std::printf("atlas point queries (1 thread, %s): wall %.1f M/s, cpu %.1f M/s", label,
              kRounds * pts.size() / q / 1e6, kRounds * pts.size() / qc / 1e6);
  return shaded;
}

/// 4. Atlas point queries on one thread: points sorted by column, as a planner's or a path's
/// queries are (spatially coherent), then in random order.
void bench_queries(const helio::shadow::Atlas& atlas, const AtlasGrid& g, std::mt19937_64& rng) {
  constexpr double kQueryTopM = 60;  // points up to this height above the grid floor
  std::uniform_real_distribution<double> U(0, 1);
  std::vector<Eigen::Vector3d> pts(1 << 20);
  for (auto& p : pts) {
    p = {g.x_min_m + U(rng) * (g.x_max_m() - g.x_min_m),
         g.y_min_m + U(rng) * (g.y_max_m() - g.y_min_m), g.z0_m + U(rng) * kQueryTopM};
  }
  std::sort(pts.begin(), pts.end(), [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    return std::floor(a.y() - g.y_min_m) * g.nx + (a.x() - g.x_min_m) <
           std::floor(b.y() - g.y_min_m) * g.nx + (b.x() - g.x_min_m);
  });
  const std::size_t shaded = query_rounds(atlas, pts, "coherent");
  std::printf(" (%zu shaded)\n", shaded);
  std::shuffle(pts.begin(), pts.end(), rng);
  query_rounds(atlas, pts, "random order");
  std::printf("\n");
}

// ---------------------------------------------------------------------------------------------
// City mode: atlas file format version 1 against version 2 on the tiles of a city.

namespace fs = std::filesystem;
using helio::shadow::Atlas;
using helio::shadow::AtlasData;
using helio::shadow::CellRange;
using helio::shadow::Light;
using helio::shadow::SlotShadow;

constexpr double kDayStepS = 900;          // 15-minute slots
constexpr std::size_t kQuerySlots = 8;     // slots per query tile kept in memory for version 1
constexpr double kQueryHeightM = 60;       // query points from the ground up to this height
constexpr std::size_t kQueryBatch = 4096;  // points per benchmark iteration

std::vector<std::string> split_ids(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  for (std::string id; std::getline(in, id, ',');) {
    if (!id.empty()) out.push_back(id);
  }
  return out;
}

/// Bytes format version 1 takes for `d`: 256 (header) + 48 per slot + 4 (C + 1) per slot
/// (column offsets) + 4 per range + 32 (SHA-256), as its writer laid the file out.
std::uint64_t v1_bytes(const AtlasData& d) {
  std::uint64_t ranges = 0;
  for (const auto& sh : d.shadows) ranges += sh.ranges.size();
  const std::uint64_t slots = d.slots.size(), cols = d.grid.columns();
  return 256 + 48 * slots + 4 * slots * (cols + 1) + 4 * ranges + 32;
}

/// Columns (summed over slots) with no range, one range from the ground, one floating range,
/// and more ranges: what version 2's column codes distinguish.
struct ColumnClasses {
  std::uint64_t sunlit = 0, ground = 0, floating = 0, list = 0;
};
ColumnClasses classify(const AtlasData& d) {
  ColumnClasses c;
  for (const auto& sh : d.shadows) {
    for (std::size_t col = 0; col + 1 < sh.offsets.size(); ++col) {
      const auto r = sh.column(col);
      if (r.empty()) {
        ++c.sunlit;
      } else if (r.size() > 1) {
        ++c.list;
      } else {
        ++(r[0].k0 == 0 ? c.ground : c.floating);
      }
    }
  }
  return c;
}

/// Version 1's Atlas::lookup (atlas_file.cpp before version 2) over one slot in memory: the
/// same bounds tests, then the column's offsets and a scan of its ranges.
Light v1_lookup(const AtlasGrid& g, const SlotShadow& sh, const Eigen::Vector3d& p, double inv_res,
                bool top_covers_mesh) {
  const double fx = (p.x() - g.x_min_m) * inv_res;
  const double fy = (p.y() - g.y_min_m) * inv_res;
  if (!(fx >= 0 && fx < g.nx && fy >= 0 && fy < g.ny)) return Light::kUnknown;
  const double fz = (p.z() - g.z0_m) * inv_res;
  if (fz < 0) return Light::kShaded;
  if (!(fz < g.nz)) return top_covers_mesh ? Light::kSunlit : Light::kUnknown;
  const std::size_t c = static_cast<std::size_t>(fy) * g.nx + static_cast<std::size_t>(fx);
  const auto k = static_cast<std::uint32_t>(fz);
  const std::uint32_t* off = sh.offsets.data();
  const CellRange* r = sh.ranges.data();
  for (std::uint32_t i = off[c], e = off[c + 1]; i < e; ++i) {
    if (k < r[i].k0) return Light::kSunlit;
    if (k < r[i].k1) return Light::kShaded;
  }
  return Light::kSunlit;
}

/// What the query benchmarks of one tile need.
struct QueryTile {
  std::string id;
  AtlasGrid grid;
  bool top_covers_mesh = false;
  std::vector<SlotShadow> slots;        ///< kQuerySlots slots of the day, for version 1.
  std::vector<std::size_t> slot_index;  ///< Their indexes in the version-2 atlas.
  std::optional<Atlas> atlas;           ///< The version-2 file, mapped.
  std::vector<Eigen::Vector3d> coherent, random;
};

struct TileResult {
  std::string id;
  std::size_t buildings = 0;
  std::uint32_t nz = 0;
  std::size_t slots = 0;
  std::uint64_t columns = 0, v1 = 0, v2 = 0;
  double build_s = 0, write_s = 0, open_s = 0;
  ColumnClasses classes;
};

void make_query_points(QueryTile& q, std::mt19937_64& rng) {
  const AtlasGrid& g = q.grid;
  std::uniform_real_distribution<double> U(0, 1);
  const double top = std::min(kQueryHeightM, g.nz * g.resolution_m);
  q.coherent.resize(1 << 20);
  for (auto& p : q.coherent) {
    p = {g.x_min_m + U(rng) * (g.x_max_m() - g.x_min_m),
         g.y_min_m + U(rng) * (g.y_max_m() - g.y_min_m), g.z0_m + U(rng) * top};
  }
  q.random = q.coherent;
  std::sort(q.coherent.begin(), q.coherent.end(), [&](const auto& a, const auto& b) {
    return std::floor(a.y() - g.y_min_m) * g.nx + (a.x() - g.x_min_m) <
           std::floor(b.y() - g.y_min_m) * g.nx + (b.x() - g.x_min_m);
  });
}

/// Builds tile `tile`'s day at 1 m over its square, writes version 2 to `out` and measures.
/// With `q`, keeps what the query benchmarks need.
TileResult bench_tile(const fs::path& city_dir, const helio::mapping::CityManifest& city,
                      const helio::mapping::CityTile& tile, const fs::path& out, QueryTile* q) {
  auto bundle = helio::mapping::load_bundle(city_dir / tile.file);
  const auto& md = bundle.metadata;
  const double half = city.tile_size_m / 2;  // the tile frame's origin is the square's centre
  helio::shadow::AtlasGridOptions opt;
  opt.resolution_m = 1.0;
  opt.extent = Eigen::AlignedBox2d(Eigen::Vector2d(-half, -half), Eigen::Vector2d(half, half));
  Eigen::AlignedBox3d bbox = md.bbox;
  if (bbox.isEmpty()) {  // no building: a flat ground at 0 and the default margin above it
    bbox = Eigen::AlignedBox3d(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
  }
  const auto slots = helio::shadow::daylight_slots(
      md.origin, helio::shadow::parse_iso8601("2024-06-21T00:00:00Z"),
      helio::shadow::parse_iso8601("2024-06-21T23:59:59Z"), kDayStepS);
  TileResult r;
  r.id = tile.id;
  r.buildings = tile.buildings;
  const auto t0 = Clock::now();
  AtlasData data =
      helio::shadow::build_atlas(bundle.mesh, md.bundle_id, md.origin, bbox, slots, opt, kDayStepS);
  r.build_s = seconds_since(t0);
  r.nz = data.grid.nz;
  r.slots = slots.size();
  r.columns = data.grid.columns();
  r.v1 = v1_bytes(data);
  r.classes = classify(data);
  const auto t1 = Clock::now();
  helio::shadow::write_atlas(data, out);
  r.write_s = seconds_since(t1);
  r.v2 = fs::file_size(out);
  const auto t2 = Clock::now();
  Atlas atlas = Atlas::open(out, md.bundle_id);
  r.open_s = seconds_since(t2);
  if (q != nullptr) {
    q->id = tile.id;
    q->grid = data.grid;
    q->top_covers_mesh = data.grid.z_top_m() >= data.mesh_top_z_m;
    for (std::size_t i = 0; i < kQuerySlots && !slots.empty(); ++i) {
      const std::size_t s = i * slots.size() / kQuerySlots;
      q->slot_index.push_back(s);
      q->slots.push_back(std::move(data.shadows[s]));
    }
    q->atlas.emplace(std::move(atlas));
  }
  return r;
}

void print_result(const TileResult& r) {
  const double cs = static_cast<double>(r.columns) * static_cast<double>(r.slots);
  const double n = static_cast<double>(r.classes.sunlit + r.classes.ground + r.classes.floating +
                                       r.classes.list);
  std::printf(
      "tile %s: %zu buildings, nz %u, %zu slots; v1 %.1f MB (%.3f B/col-slot), v2 %.2f MB "
      "(%.4f B/col-slot), v1/v2 %.1fx; columns sunlit %.1f%% ground %.1f%% floating %.2f%% "
      "list %.2f%%; build %.1f s, write %.2f s, open %.3f s\n",
      r.id.c_str(), r.buildings, r.nz, r.slots, r.v1 / 1e6, r.v1 / cs, r.v2 / 1e6, r.v2 / cs,
      static_cast<double>(r.v1) / static_cast<double>(r.v2), 100 * r.classes.sunlit / n,
      100 * r.classes.ground / n, 100 * r.classes.floating / n, 100 * r.classes.list / n, r.build_s,
      r.write_s, r.open_s);
  std::fflush(stdout);
}

/// Google Benchmark: batches of kQueryBatch points, the slot changing every pass over them.
void register_queries(std::vector<std::unique_ptr<QueryTile>>& queries) {
  for (auto& qp : queries) {
    QueryTile* q = qp.get();
    for (const bool coherent : {true, false}) {
      const auto* pts = coherent ? &q->coherent : &q->random;
      const std::string suffix = q->id + (coherent ? "/coherent" : "/random");
      auto run = [q, pts](benchmark::State& st, bool v2) {
        const double inv_res = 1.0 / q->grid.resolution_m;
        std::size_t at = 0, shaded = 0;
        for (auto _ : st) {
          const std::size_t s = (at / pts->size()) % q->slots.size();
          const std::size_t base = at % pts->size();
          for (std::size_t i = base; i < base + kQueryBatch; ++i) {
            const Light l =
                v2 ? q->atlas->lookup((*pts)[i], q->slot_index[s])
                   : v1_lookup(q->grid, q->slots[s], (*pts)[i], inv_res, q->top_covers_mesh);
            shaded += l == Light::kShaded;
          }
          at += kQueryBatch;
        }
        benchmark::DoNotOptimize(shaded);
        st.SetItemsProcessed(static_cast<std::int64_t>(st.iterations() * kQueryBatch));
      };
      benchmark::RegisterBenchmark(("v1/" + suffix).c_str(),
                                   [run](benchmark::State& st) { run(st, false); });
      benchmark::RegisterBenchmark(("v2/" + suffix).c_str(),
                                   [run](benchmark::State& st) { run(st, true); });
    }
  }
}

int city_mode(int argc, char** argv) {
  const fs::path city_dir = argv[2];
  std::vector<std::string> only, query_ids;
  std::vector<char*> rest = {argv[0]};
  for (int i = 3; i < argc; ++i) {
    if (std::strcmp(argv[i], "--tiles") == 0 && i + 1 < argc) {
      only = split_ids(argv[++i]);
    } else if (std::strcmp(argv[i], "--query-tiles") == 0 && i + 1 < argc) {
      query_ids = split_ids(argv[++i]);
    } else {
      rest.push_back(argv[i]);
    }
  }
  const auto city = helio::mapping::load_city_manifest(city_dir);
  std::printf("city %s: %zu tiles of %.0f m, %d threads\n", city_dir.c_str(), city.tiles.size(),
              city.tile_size_m, tbb::info::default_concurrency());
  const fs::path out = fs::temp_directory_path() / "bench_city_tile.atlas";
  std::vector<std::unique_ptr<QueryTile>> queries;
  std::vector<fs::path> query_files;
  TileResult total;
  double col_slots = 0;
  std::mt19937_64 rng(1);
  for (const auto& tile : city.tiles) {
    const bool wanted = only.empty() || std::find(only.begin(), only.end(), tile.id) != only.end();
    const bool query = std::find(query_ids.begin(), query_ids.end(), tile.id) != query_ids.end();
    if (!wanted && !query) continue;
    fs::path file = out;
    if (query) {
      queries.push_back(std::make_unique<QueryTile>());
      file = fs::temp_directory_path() / ("bench_city_" + tile.id + ".atlas");
      query_files.push_back(file);
    }
    const TileResult r =
        bench_tile(city_dir, city, tile, file, query ? queries.back().get() : nullptr);
    if (query) make_query_points(*queries.back(), rng);
    print_result(r);
    total.v1 += r.v1;
    total.v2 += r.v2;
    total.columns += r.columns;
    total.build_s += r.build_s;
    col_slots += static_cast<double>(r.columns) * static_cast<double>(r.slots);
  }
  fs::remove(out);
  std::printf(
      "total over %.1f M columns: v1 %.2f GB (%.3f B/col-slot), v2 %.3f GB (%.4f B/col-slot), "
      "v1/v2 %.1fx, build %.0f s\n",
      total.columns / 1e6, total.v1 / 1e9, total.v1 / col_slots, total.v2 / 1e9,
      total.v2 / col_slots, static_cast<double>(total.v1) / static_cast<double>(total.v2),
      total.build_s);
  std::fflush(stdout);
  if (!queries.empty()) {
    int bargc = static_cast<int>(rest.size());
    benchmark::Initialize(&bargc, rest.data());
    register_queries(queries);
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
  }
  queries.clear();
  for (const auto& f : query_files) fs::remove(f);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc > 2 && std::strcmp(argv[1], "--city") == 0) return city_mode(argc, argv);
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

  const double slot_ms_all = bench_slots(raster, cells, threads);
  std::mt19937_64 rng(1);  // one stream for the sample and the query points: repeatable runs
  bench_naive(city, g, cells, threads, slot_ms_all, rng);
  const std::filesystem::path file = std::filesystem::temp_directory_path() / "bench_berlin.atlas";
  bench_whole_day(city, opt, file);
  const auto t2 = Clock::now();
  const auto atlas = helio::shadow::Atlas::open(file, city.id);
  std::printf("open + verify (every block's CRC-32 and structure, SHA-256): %.0f ms\n",
              seconds_since(t2) * 1e3);
  bench_queries(atlas, g, rng);
  std::filesystem::remove(file);
  return 0;
}
