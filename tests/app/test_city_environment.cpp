// CityEnvironment (app/city_environment.hpp) on a real city: two Berlin LoD2 files as 500 m
// tiles with a city atlas of two units per tile (city_atlas_fixture.hpp). Truths: each tile's
// own LocalEnvironment built here from the tile's bundle and atlas files, PROJ through
// mapping::Georeference (the conversion the import used), and the tiles' squares.
#include "app/city_atlas_fixture.hpp"

#include "helio/app/city_environment.hpp"
#include "helio/app/world.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/server/client.hpp"
#include "helio/shadow/local_environment.hpp"
#include "server/line_client.hpp"
#include "server/running_server.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <fstream>
#include <iostream>
#include <map>
#include <random>
#include <set>
#include <thread>

namespace helio::app {
namespace {

namespace fs = std::filesystem;
using test::city_atlas_fixture;
using test::CityAtlasFixture;

constexpr double kHeightLoM = -5.0;   // relative to the tile origin (the city's ground)
constexpr double kHeightHiM = 80.0;   // above the highest Kreuzberg roofs
constexpr double kNearBorderM = 1.0;  // "near a tile border"

/// What the tests open the city for: a 6 m clearance cap over a 0..20 m band (local z), so
/// each tile's clearance map covers -6..26 m only (the map's build is most of the test time).
WorldUse test_use() {
  WorldUse use;
  use.max_clearance_m = 6.0;
  use.altitude_band = AltitudeBand{0.0, 20.0};
  return use;
}
CityEnvironmentOptions test_options(std::size_t max_open) {
  CityEnvironmentOptions o;
  o.max_open_tiles = max_open;
  o.use = test_use();
  return o;
}

/// Index of the tile whose half-open square holds (x, y), by scanning the squares.
std::optional<std::size_t> owner(const mapping::CityManifest& m, double x, double y) {
  for (std::size_t i = 0; i < m.tiles.size(); ++i) {
    const auto& b = m.tiles[i].bounds;
    if (x >= b.min().x() && x < b.max().x() && y >= b.min().y() && y < b.max().y()) return i;
  }
  return std::nullopt;
}

/// Random CRS points over the city: half uniform over the squares, half within 1 m of a
/// square's border (both sides).
std::vector<Eigen::Vector3d> random_points(const CityAtlasFixture& f, std::size_t n,
                                           unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double h0 = f.manifest.tiles.front().origin.h_m;
  std::vector<Eigen::Vector3d> out;
  for (std::size_t i = 0; i < n; ++i) {
    const auto& t = f.manifest.tiles[rng() % f.manifest.tiles.size()];
    const double ux = unit(rng), uy = unit(rng);
    Eigen::Vector2d p =
        t.bounds.min() + Eigen::Vector2d(ux * t.bounds.sizes().x(), uy * t.bounds.sizes().y());
    if (i % 2 == 1) {  // move onto a border, +-1 m
      const double off = (2 * unit(rng) - 1) * kNearBorderM;
      if (rng() % 2)
        p.x() = (rng() % 2 ? t.bounds.min().x() : t.bounds.max().x()) + off;
      else
        p.y() = (rng() % 2 ? t.bounds.min().y() : t.bounds.max().y()) + off;
    }
    out.emplace_back(p.x(), p.y(), h0 + kHeightLoM + unit(rng) * (kHeightHiM - kHeightLoM));
  }
  return out;
}

/// Each tile's LocalEnvironment per atlas unit, built here from the files.
class Reference {
 public:
  explicit Reference(const CityAtlasFixture& f) : f_(f) {
    for (const auto& tile : f.manifest.tiles) {
      auto bundle = std::make_shared<mapping::CityBundle>(mapping::load_bundle(f.city / tile.file));
      std::vector<std::pair<std::size_t, std::shared_ptr<shadow::LocalEnvironment>>> units;
      for (const auto& u : f.atlas_manifest.units) {
        if (u.tile_id != tile.id) continue;
        auto atlas = shadow::Atlas::open(f.atlas / u.file);
        const auto o = environment_options(bundle->occupancy->bounds(), &atlas, test_use(),
                                           shadow::ShadowMode::atlas);
        units.emplace_back(u.first_slot,
                           std::make_shared<shadow::LocalEnvironment>(bundle, o, std::move(atlas)));
      }
      envs_.push_back(std::move(units));
    }
  }
  /// The unit whose slots are within half a step of t, else the first.
  const shadow::LocalEnvironment& at(std::size_t tile, shadow::UtcTime t) const {
    for (const auto& [first, env] : envs_[tile]) {
      const double t0 = f_.atlas_manifest.slot_times[first].unix_s - 0.5 * test::kFixtureStepS;
      const double t1 =
          f_.atlas_manifest.slot_times[first + test::kFixtureSlotsPerUnit - 1].unix_s +
          0.5 * test::kFixtureStepS;
      if (t.unix_s >= t0 && t.unix_s <= t1) return *env;
    }
    return *envs_[tile].front().second;
  }

 private:
  const CityAtlasFixture& f_;
  std::vector<std::vector<std::pair<std::size_t, std::shared_ptr<shadow::LocalEnvironment>>>> envs_;
};

/// At a slot, half an hour after one (same unit by the time rule), and 3 h after the last slot
/// (no unit: the exact fallback of the first unit's environment).
std::vector<shadow::UtcTime> test_times() {
  return {shadow::UtcTime{test::kFixtureStartUnixS + 1 * test::kFixtureStepS},
          shadow::UtcTime{test::kFixtureStartUnixS + 2 * test::kFixtureStepS + 1800},
          shadow::UtcTime{test::kFixtureStartUnixS + 3 * test::kFixtureStepS + 3 * 3600}};
}

TEST(CityEnvironment, ConversionToTileFramesIsWithinAMillimetreOfProj) {
  const auto& f = city_atlas_fixture();
  const CityEnvironment city(f.city, f.atlas);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  double worst = 0, worst_wgs84 = 0;
  for (std::size_t i = 0; i < f.manifest.tiles.size(); ++i) {
    const auto& tile = f.manifest.tiles[i];
    const mapping::Georeference proj(f.manifest.crs, tile.origin);
    for (int k = 0; k < 200; ++k) {
      const Eigen::Vector2d lo = tile.bounds.min().array() - kNearBorderM;
      const Eigen::Vector2d size = tile.bounds.sizes().array() + 2 * kNearBorderM;
      const Eigen::Vector3d p(lo.x() + unit(rng) * size.x(), lo.y() + unit(rng) * size.y(),
                              tile.origin.h_m - 50 + unit(rng) * 350);
      worst = std::max(worst, (city.to_tile_frame(i, p) - proj.to_local(p)).norm());
      const mapping::GeoPoint g = proj.to_geographic(p);
      worst_wgs84 =
          std::max(worst_wgs84, (city.from_wgs84({g.lat_deg, g.lon_deg, g.h_m}) - p).norm());
    }
  }
  EXPECT_LT(worst, 1e-3) << "CRS -> tile frame vs PROJ, metres";
  EXPECT_LT(worst_wgs84, 1e-6) << "WGS84 -> CRS vs PROJ's inverse, metres";
  std::cout << "conversion: worst " << worst << " m from PROJ over the tiles\n";
}

TEST(CityEnvironment, EveryQueryEqualsTheOwningTilesLocalEnvironment) {
  const auto& f = city_atlas_fixture();
  const CityEnvironment city(f.city, f.atlas, test_options(16));
  const Reference ref(f);
  const auto points = random_points(f, 400, 11);
  std::size_t near_border = 0, sunlit = 0, occupied = 0, compared = 0, clear = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d& p = points[i];
    const auto tile = owner(f.manifest, p.x(), p.y());
    ASSERT_EQ(city.tile_at(p.x(), p.y()), tile) << i;
    if (!tile) {
      EXPECT_EQ(city.occupancy(p), shadow::Occupancy::unknown);
      EXPECT_FALSE(city.sunlit(p, test_times()[0]));
      continue;
    }
    const auto& b = f.manifest.tiles[*tile].bounds;
    near_border += (b.exteriorDistance(p.head<2>()) < 1e-9 &&
                    std::min({p.x() - b.min().x(), b.max().x() - p.x(), p.y() - b.min().y(),
                              b.max().y() - p.y()}) < kNearBorderM);
    const Eigen::Vector3d local = city.to_tile_frame(*tile, p);
    const auto& base = ref.at(*tile, test_times()[0]);
    ASSERT_EQ(city.occupancy(p), base.occupancy(local)) << i;
    occupied += base.occupancy(local) == shadow::Occupancy::occupied;
    if (i % 20 == 0) {
      ASSERT_EQ(city.clearance(p), base.clearance(local)) << i;
      clear += base.clearance(local) > 0;
    }
    for (const shadow::UtcTime t : test_times()) {
      if (t.unix_s == test_times()[2].unix_s && i % 20 != 0) continue;  // exact: fewer points
      const bool expect = ref.at(*tile, t).sunlit(local, t);
      ASSERT_EQ(city.sunlit(p, t), expect) << i;
      sunlit += expect;
    }
    if (i % 10 == 0) {
      shadow::Pose pose;
      pose.position = p;
      pose.heading_rad = 0.3;
      shadow::Pose lp = pose;
      lp.position = local;
      ASSERT_EQ(city.solar_power(pose, test_times()[1]),
                ref.at(*tile, test_times()[1]).solar_power(lp, test_times()[1]));
    }
    ++compared;
  }
  EXPECT_GT(compared, 330u);
  EXPECT_GT(near_border, 100u);
  EXPECT_GT(sunlit, 100u);
  EXPECT_GT(occupied, 15u);
  EXPECT_GT(clear, 2u);
}

TEST(CityEnvironment, BatchesSpanningTilesEqualSingleQueries) {
  const auto& f = city_atlas_fixture();
  const CityEnvironment city(f.city, f.atlas, test_options(16));
  auto points = random_points(f, 300, 23);
  points.push_back({0, 0, 0});  // in no tile
  std::set<std::optional<std::size_t>> tiles;
  for (const auto& p : points) tiles.insert(owner(f.manifest, p.x(), p.y()));
  ASSERT_GE(tiles.size(), 4u);  // 3 tiles and "none" at least
  const auto occ = city.occupancy_batch(points);
  const auto clr = city.clearance_batch(points);
  std::vector<shadow::Pose> poses(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) poses[i].position = points[i];
  for (const shadow::UtcTime t : {test_times()[0], test_times()[1]}) {
    const auto lit = city.sunlit_batch(points, t);
    const auto pow = city.solar_power_batch(poses, t);
    for (std::size_t i = 0; i < points.size(); ++i) {
      ASSERT_EQ(lit[i], city.sunlit(points[i], t)) << i;
      ASSERT_EQ(pow[i], city.solar_power(poses[i], t)) << i;
    }
  }
  for (std::size_t i = 0; i < points.size(); ++i) {
    ASSERT_EQ(occ[i], city.occupancy(points[i])) << i;
    ASSERT_EQ(clr[i], city.clearance(points[i])) << i;
  }
}

TEST(CityEnvironment, AtMostNTilesAreOpenUnderConcurrentQueries) {
  const auto& f = city_atlas_fixture();
  constexpr std::size_t kMaxOpen = 2;
  const CityEnvironment city(f.city, f.atlas, test_options(kMaxOpen));
  const CityEnvironment all(f.city, f.atlas, test_options(16));
  const auto points = random_points(f, 80, 31);
  const shadow::UtcTime t = test_times()[0];
  std::vector<bool> expect(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) expect[i] = all.sunlit(points[i], t);
  std::atomic<std::size_t> wrong{0};
  std::vector<std::thread> threads;
  for (unsigned k = 0; k < 4; ++k)
    threads.emplace_back([&, k] {
      for (std::size_t i = k; i < points.size(); i += 4) {
        if (city.sunlit(points[i], t) != expect[i]) ++wrong;
        if (i % 20 == k) {  // a batch over several tiles now and then
          const std::vector<Eigen::Vector3d> batch(
              points.begin() + i, points.begin() + std::min(i + 30, points.size()));
          const auto r = city.sunlit_batch(batch, t);
          for (std::size_t j = 0; j < r.size(); ++j) wrong += r[j] != expect[i + j];
        }
      }
    });
  for (auto& th : threads) th.join();
  EXPECT_EQ(wrong.load(), 0u);
  EXPECT_LE(city.peak_open_tiles(), kMaxOpen);
  EXPECT_LE(city.open_tiles(), kMaxOpen);
  EXPECT_GT(city.tile_opens(), f.manifest.tiles.size());  // tiles were closed and reopened
}

TEST(CityEnvironment, ACorruptUnitIsRefusedNamingItsTileWhileOthersAnswer) {
  const auto& f = city_atlas_fixture();
  helio::test::TempDir tmp("helio_city_corrupt_");
  const fs::path atlas = tmp.path() / "atlas";
  fs::copy(f.atlas, atlas, fs::copy_options::recursive);
  // The tile with the most buildings; flip one byte in the middle of its second unit.
  std::size_t bad = 0;
  for (std::size_t i = 0; i < f.manifest.tiles.size(); ++i)
    if (f.manifest.tiles[i].buildings > f.manifest.tiles[bad].buildings) bad = i;
  const std::string bad_id = f.manifest.tiles[bad].id;
  fs::path unit_file;
  for (const auto& u : f.atlas_manifest.units)
    if (u.tile_id == bad_id && u.first_slot == test::kFixtureSlotsPerUnit)
      unit_file = atlas / u.file;
  ASSERT_FALSE(unit_file.empty());
  {
    std::fstream io(unit_file, std::ios::in | std::ios::out | std::ios::binary);
    io.seekg(static_cast<std::streamoff>(fs::file_size(unit_file) / 2));
    char c = 0;
    io.read(&c, 1);
    c = static_cast<char>(c ^ 0x5a);
    io.seekp(static_cast<std::streamoff>(fs::file_size(unit_file) / 2));
    io.write(&c, 1);
  }
  const CityEnvironment city(f.city, atlas);
  const CityEnvironment good(f.city, f.atlas);
  const Eigen::Vector3d centre(f.manifest.tiles[bad].bounds.center().x(),
                               f.manifest.tiles[bad].bounds.center().y(),
                               f.manifest.tiles[bad].origin.h_m + 30);
  try {
    (void)city.sunlit(centre, test_times()[0]);
    FAIL() << "a tile with a corrupt unit answered";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("tile " + bad_id), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("refused"), std::string::npos) << e.what();
  }
  EXPECT_THROW((void)city.occupancy(centre), InputError);  // stays refused
  std::size_t answered = 0;
  for (const auto& p : random_points(f, 300, 41)) {
    const auto tile = owner(f.manifest, p.x(), p.y());
    if (!tile || *tile == bad) continue;
    ASSERT_EQ(city.sunlit(p, test_times()[1]), good.sunlit(p, test_times()[1]));
    ASSERT_EQ(city.occupancy(p), good.occupancy(p));
    ++answered;
  }
  EXPECT_GT(answered, 200u);
}

TEST(CityEnvironment, BoundsAreTheSquaresAndInfoSaysCity) {
  const auto& f = city_atlas_fixture();
  const CityEnvironment city(f.city, {});
  Eigen::AlignedBox2d squares;
  for (const auto& t : f.manifest.tiles) squares.extend(t.bounds);
  EXPECT_EQ(city.bounds().min().head<2>(), squares.min());
  EXPECT_EQ(city.bounds().max().head<2>(), squares.max());
  const auto info = city.info();
  EXPECT_EQ(info.kind, "city");
  EXPECT_EQ(info.crs, "EPSG:25833");
  EXPECT_EQ(info.tiles, f.manifest.tiles.size());
  EXPECT_EQ(info.atlas_slots.count, 0u);  // opened without its atlas
  // With it: the slots the fixture wrote (four, 2 h apart from 08:00 UTC).
  const auto with_atlas = CityEnvironment(f.city, f.atlas).info().atlas_slots;
  EXPECT_EQ(with_atlas.count, 4u);
  EXPECT_EQ(with_atlas.first.unix_s, test::kFixtureStartUnixS);
  EXPECT_EQ(with_atlas.last.unix_s, test::kFixtureStartUnixS + 3 * test::kFixtureStepS);
  EXPECT_EQ(with_atlas.step_s, test::kFixtureStepS);
  EXPECT_THROW(CityEnvironment(f.city, f.city), InputError);  // not an atlas dir
}

TEST(CityServer, Wgs84PositionsOverASocketEqualCrsOnesAndTheClientWorks) {
  const auto& f = city_atlas_fixture();
  const CityEnvironment city(f.city, f.atlas);
  server::CityServices services;
  services.from_wgs84 = [&city](const Eigen::Vector3d& g) { return city.from_wgs84(g); };
  server::test::RunningServer running(city, {}, services);
  server::test::LineClient c(running.port);
  const auto points = random_points(f, 120, 53);
  const mapping::Georeference proj(f.manifest.crs, f.manifest.tiles.front().origin);
  nlohmann::json crs = nlohmann::json::array(), wgs = nlohmann::json::array();
  for (const auto& p : points) {
    crs.push_back({p.x(), p.y(), p.z()});
    const mapping::GeoPoint g = proj.to_geographic(p);
    wgs.push_back({g.lat_deg, g.lon_deg, g.h_m});
  }
  const std::string time = "2026-06-21T10:00:00Z";
  for (const char* method : {"sunlit", "occupancy"}) {
    nlohmann::json a = {{"id", 1}, {"method", method}, {"params", {{"points", crs}}}};
    nlohmann::json b = {
        {"id", 2}, {"method", method}, {"params", {{"points", wgs}, {"frame", "wgs84"}}}};
    nlohmann::json a2 = a;
    a2["params"]["frame"] = "crs";
    if (std::string(method) == "sunlit")
      a["params"]["time"] = b["params"]["time"] = a2["params"]["time"] = time;
    const auto ra = c.call(a), rb = c.call(b), ra2 = c.call(a2);
    ASSERT_TRUE(ra.contains("result")) << ra.dump();
    ASSERT_TRUE(rb.contains("result")) << rb.dump();
    EXPECT_EQ(ra["result"], rb["result"]) << method;
    EXPECT_EQ(ra["result"], ra2["result"]) << method;
    // And what the environment answers directly.
    const auto direct = city.occupancy_batch(points);
    if (std::string(method) == "occupancy") {
      for (std::size_t i = 0; i < points.size(); ++i) {
        EXPECT_EQ(ra["result"]["occupancy"][i], shadow::to_string(direct[i])) << i;
      }
    }
  }
  const auto bad =
      c.call({{"id", 3},
              {"method", "sunlit"},
              {"params", {{"point", {52.5, 13.4, 40}}, {"frame", "etrs"}, {"time", time}}}});
  EXPECT_EQ(bad["error"]["code"], -32602) << bad.dump();
  // A server without a WGS84 conversion (a bundle's) refuses "wgs84".
  const server::Dispatcher plain(city, std::nullopt, server::Limits{});
  server::Dispatcher::Session session;
  const auto refused = nlohmann::json::parse(
      plain
          .handle(nlohmann::json{{"id", 4},
                                 {"method", "occupancy"},
                                 {"params", {{"point", {52.5, 13.4, 40}}, {"frame", "wgs84"}}}}
                      .dump(),
                  session)
          .reply);
  EXPECT_EQ(refused["error"]["code"], -32602) << refused.dump();
  EXPECT_NE(refused["error"]["message"].get<std::string>().find("no WGS84 conversion"),
            std::string::npos);
  // The C++ client on a city, unchanged.
  const server::RemoteEnvironment remote("127.0.0.1:" + std::to_string(running.port));
  EXPECT_TRUE(remote.bounds().isApprox(city.bounds()));
  const auto t = shadow::UtcTime{test::kFixtureStartUnixS + test::kFixtureStepS};
  EXPECT_EQ(remote.occupancy_batch(points), city.occupancy_batch(points));
  EXPECT_EQ(remote.sunlit_batch(points, t), city.sunlit_batch(points, t));
}

}  // namespace
}  // namespace helio::app
