// City serving throughput (docs/performance.md, "Serving a city"): sunlit and occupancy batches
// on a CityEnvironment against the same batches on one tile's LocalEnvironment, side by side
// in one run. The city is the tests' fixture (tests/app/city_atlas_fixture.hpp): two Berlin
// LoD2 files as 500 m tiles at 4 m voxels, a city atlas of 4 m cells, two units per tile.
//
//   build/bench/bench_city [POINTS]
//   build/bench/bench_city --city CITY --atlas ATLASDIR [POINTS]   (a real city: cold and warm)
//
// Rows: "tile" is the tile's own LocalEnvironment at points already in its frame; "city, one
// tile" the CityEnvironment at the same points in the CRS (routing + conversion + the same
// LocalEnvironment); "city, all tiles" CRS points spread over all 8 tiles (batches span
// tiles); "sunlit req" rows the same batches as protocol request lines through the server's
// Dispatcher (parse, validate, answer, reply text; no socket). Warm: every tile opened first. Each
// row is the best of kRepeats runs, interleaved so that a load spike hits all rows alike.
#include "app/city_atlas_fixture.hpp"

#include "helio/app/city_environment.hpp"
#include "helio/mapping/city.hpp"
#include "helio/server/protocol.hpp"
#include "helio/shadow/city_atlas.hpp"
#include "helio/shadow/local_environment.hpp"
#include "helio/shadow/time.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace {

using helio::app::CityEnvironment;
using Clock = std::chrono::steady_clock;

constexpr std::size_t kBatch = 1000;  // points per request, as a client would batch
constexpr int kRepeats = 7;
constexpr double kHeightSpanM = 60.0;

double seconds(const std::function<void()>& f) {
  const auto t0 = Clock::now();
  f();
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::vector<Eigen::Vector3d> points_in(const Eigen::AlignedBox2d& box, double h0, std::size_t n,
                                       unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Eigen::Vector3d> out;
  for (std::size_t i = 0; i < n; ++i)
    out.emplace_back(box.min().x() + u(rng) * box.sizes().x(),
                     box.min().y() + u(rng) * box.sizes().y(), h0 + u(rng) * kHeightSpanM);
  return out;
}

/// Request lines of `sunlit` with kBatch points each, as a client sends them.
std::vector<std::string> sunlit_lines(const std::vector<Eigen::Vector3d>& pts) {
  std::vector<std::string> lines;
  for (std::size_t i = 0; i < pts.size(); i += kBatch) {
    std::ostringstream os;
    os.precision(10);
    os << R"({"id":1,"method":"sunlit","params":{"time":"2026-06-21T10:00:00Z","points":[)";
    for (std::size_t k = i; k < std::min(i + kBatch, pts.size()); ++k)
      os << (k == i ? "" : ",") << "[" << pts[k].x() << "," << pts[k].y() << "," << pts[k].z()
         << "]";
    os << "]}}";
    lines.push_back(os.str());
  }
  return lines;
}

template <class Query>
void batched(const std::vector<Eigen::Vector3d>& pts, std::size_t& sink, const Query& q) {
  std::vector<Eigen::Vector3d> batch;
  for (std::size_t i = 0; i < pts.size(); i += kBatch) {
    batch.assign(pts.begin() + i, pts.begin() + std::min(i + kBatch, pts.size()));
    sink += q(batch);
  }
}

/// A real city and its atlas: sunlit batches at random points over every tile, from 0 to
/// kHeightSpanM above the lowest tile origin, at the atlas's middle slot. "cold" is the first
/// pass of a fresh CityEnvironment (every tile opened on first use: its bundle read, its atlas
/// units mapped and verified); "warm" the best of kRepeats passes after it.
int real_city(const std::string& city_dir, const std::string& atlas_dir, std::size_t n) {
  const auto manifest = helio::mapping::load_city_manifest(city_dir);
  const auto atlas = helio::shadow::load_city_atlas_manifest(atlas_dir);
  Eigen::AlignedBox2d all;
  double h0 = 1e300;
  for (const auto& ti : manifest.tiles) all.extend(ti.bounds), h0 = std::min(h0, ti.origin.h_m);
  const auto pts = points_in(all, h0, n, 3);
  const helio::shadow::UtcTime t = atlas.slot_times.at(atlas.slot_times.size() / 2);
  helio::app::CityEnvironmentOptions options;
  options.max_open_tiles = manifest.tiles.size();
  const CityEnvironment city(city_dir, atlas_dir, options);
  std::size_t sink = 0;
  auto pass = [&] {
    batched(pts, sink, [&](const auto& b) {
      const auto r = city.sunlit_batch(b, t);
      return static_cast<std::size_t>(std::count(r.begin(), r.end(), true));
    });
  };
  const double cold_s = seconds(pass);
  double warm_s = 1e300;
  for (int r = 0; r < kRepeats; ++r) warm_s = std::min(warm_s, seconds(pass));
  std::printf("%s: %zu tiles, %zu points over all of them, batches of %zu, slot %s\n",
              city_dir.c_str(), manifest.tiles.size(), n, kBatch,
              helio::shadow::format_iso8601(t).c_str());
  std::printf("sunlit cold (tiles opened on first use) %8.3f M points/s  (%.2f s)\n",
              n / cold_s / 1e6, cold_s);
  std::printf("sunlit warm (best of %d)               %8.3f M points/s  (%.3f s)\n", kRepeats,
              n / warm_s / 1e6, warm_s);
  std::printf("(checksum %zu)\n", sink);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 5 && std::string(argv[1]) == "--city" && std::string(argv[3]) == "--atlas")
    return real_city(argv[2], argv[4], argc > 5 ? std::strtoul(argv[5], nullptr, 10) : 2000000);
  const std::size_t n = argc > 1 ? std::strtoul(argv[1], nullptr, 10) : 200000;
  std::printf("building the fixture city and atlas...\n");
  const auto& f = helio::app::test::city_atlas_fixture();
  helio::app::CityEnvironmentOptions options;
  options.max_open_tiles = 16;
  const CityEnvironment city(f.city, f.atlas, options);
  std::size_t tile = 0;
  for (std::size_t i = 0; i < f.manifest.tiles.size(); ++i)
    if (f.manifest.tiles[i].buildings > f.manifest.tiles[tile].buildings) tile = i;
  const auto& info = f.manifest.tiles[tile];
  const helio::shadow::UtcTime t{helio::app::test::kFixtureStartUnixS +
                                 helio::app::test::kFixtureStepS};
  const auto crs_one = points_in(info.bounds, info.origin.h_m, n, 1);
  std::vector<Eigen::Vector3d> local(crs_one.size());
  for (std::size_t i = 0; i < crs_one.size(); ++i) local[i] = city.to_tile_frame(tile, crs_one[i]);
  Eigen::AlignedBox2d all;
  for (const auto& ti : f.manifest.tiles) all.extend(ti.bounds);
  const auto crs_all = points_in(all, info.origin.h_m, n, 2);
  (void)city.occupancy_batch(crs_all);  // warm: every tile open
  const auto env = city.tile_environment(tile, t);

  struct Row {
    const char* name;
    std::function<void(std::size_t&)> run;
    double best_s = 1e300;
  };
  auto lit = [&](const helio::shadow::Environment& e, const std::vector<Eigen::Vector3d>& p) {
    return [&e, &p, t](std::size_t& sink) {
      batched(p, sink, [&](const auto& b) {
        const auto r = e.sunlit_batch(b, t);
        return static_cast<std::size_t>(std::count(r.begin(), r.end(), true));
      });
    };
  };
  auto occ = [](const helio::shadow::Environment& e, const std::vector<Eigen::Vector3d>& p) {
    return [&e, &p](std::size_t& sink) {
      batched(p, sink, [&](const auto& b) {
        const auto r = e.occupancy_batch(b);
        return static_cast<std::size_t>(
            std::count(r.begin(), r.end(), helio::shadow::Occupancy::free));
      });
    };
  };
  auto wire = [](const helio::shadow::Environment& e, const std::vector<Eigen::Vector3d>& p) {
    auto lines = std::make_shared<std::vector<std::string>>(sunlit_lines(p));
    auto d = std::make_shared<helio::server::Dispatcher>(e, std::nullopt, helio::server::Limits{});
    return [lines, d](std::size_t& sink) {
      helio::server::Dispatcher::Session session;
      for (const auto& line : *lines) sink += d->handle(line, session).reply.size();
    };
  };
  std::vector<Row> rows = {{"sunlit     tile", lit(*env, local)},
                           {"sunlit     city, one tile", lit(city, crs_one)},
                           {"sunlit     city, all tiles", lit(city, crs_all)},
                           {"occupancy  tile", occ(*env, local)},
                           {"occupancy  city, one tile", occ(city, crs_one)},
                           {"occupancy  city, all tiles", occ(city, crs_all)},
                           {"sunlit req tile", wire(*env, local)},
                           {"sunlit req city, one tile", wire(city, crs_one)},
                           {"sunlit req city, all tiles", wire(city, crs_all)}};
  std::size_t sink = 0;
  for (int r = 0; r < kRepeats; ++r)
    for (Row& row : rows) row.best_s = std::min(row.best_s, seconds([&] { row.run(sink); }));
  std::printf("%zu points, batches of %zu, tile %s (%zu buildings), best of %d\n", n, kBatch,
              info.id.c_str(), info.buildings, kRepeats);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const double rate = n / rows[i].best_s;
    const double base = n / rows[i - i % 3].best_s;
    std::printf("%-28s %8.2f M points/s  %5.1f %% of tile\n", rows[i].name, rate / 1e6,
                100.0 * rate / base);
  }
  std::printf("(checksum %zu)\n", sink);
  return 0;
}
