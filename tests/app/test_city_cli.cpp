// `helio query CITY ...` and `helio serve CITY --atlas ATLASDIR` as a user runs them, on the
// city of city_atlas_fixture.hpp. Truths: CityEnvironment in this process (tested against the
// tiles in test_city_environment.cpp), PROJ through mapping::Georeference, and for --exact the
// exact point test built here from gather_halo_mesh and ERFA's sun at the tile origin.
#include "app/city_atlas_fixture.hpp"

#include "helio/app/city_environment.hpp"
#include "helio/shadow/exact_shadow.hpp"
#include "helio/shadow/sun.hpp"
#include "server/line_client.hpp"
#include "support/cli.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <chrono>
#include <cmath>
#include <sstream>
#include <thread>

namespace helio::app {
namespace {

using nlohmann::json;
using test::city_atlas_fixture;

std::string triple(const Eigen::Vector3d& p) {
  std::ostringstream os;
  os.precision(17);
  os << p.x() << " " << p.y() << " " << p.z();
  return os.str();
}

TEST(CityCliQuery, OccupancySunlitAndExactOnACity) {
  const auto& f = city_atlas_fixture();
  const CityEnvironment city(f.city, f.atlas);
  // Points around the most built tile's centre, at street and roof heights.
  std::size_t tile = 0;
  for (std::size_t i = 0; i < f.manifest.tiles.size(); ++i)
    if (f.manifest.tiles[i].buildings > f.manifest.tiles[tile].buildings) tile = i;
  const auto& info = f.manifest.tiles[tile];
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 12; ++i)
    pts.emplace_back(info.bounds.min().x() + 20 + 37.0 * i, info.bounds.min().y() + 15 + 41.0 * i,
                     info.origin.h_m + 3 + 2.5 * i);
  std::string args;
  for (const auto& p : pts) args += " " + triple(p);
  const std::string time = "2026-06-21T10:00:00Z";
  const shadow::UtcTime t = shadow::parse_iso8601(time);

  const auto occ = helio::test::run_cli("query " + f.city.string() + " occupancy" + args +
                                        " --atlas " + f.atlas.string() + " --json");
  ASSERT_EQ(occ.exit_code, 0) << occ.output;
  const json o = json::parse(occ.out);
  const auto lit =
      helio::test::run_cli("query " + f.city.string() + " sunlit" + args + " --atlas " +
                           f.atlas.string() + " --time " + time + " --json");
  ASSERT_EQ(lit.exit_code, 0) << lit.output;
  const json s = json::parse(lit.out);
  const auto exact = helio::test::run_cli("query " + f.city.string() + " sunlit" + args +
                                          " --exact --time " + time + " --json");
  ASSERT_EQ(exact.exit_code, 0) << exact.output;
  const json e = json::parse(exact.out);

  const shadow::SunPosition sun =
      shadow::sun_position(info.origin.lat_deg, info.origin.lon_deg, info.origin.h_m, t);
  const shadow::ExactShadow truth(shadow::gather_halo_mesh(
      f.city, f.manifest, info.id, sun.direction_enu, shadow::TileAtlasOptions{}.halo_cap_m));
  const mapping::Georeference proj(f.manifest.crs, info.origin);
  std::size_t lit_count = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    EXPECT_EQ(o["occupancy"][i], shadow::to_string(city.occupancy(pts[i]))) << i;
    EXPECT_EQ(s["sunlit"][i], city.sunlit(pts[i], t)) << i;
    const bool want = truth.sunlit(proj.to_local(pts[i]), sun.direction_enu);
    EXPECT_EQ(e["sunlit"][i], want) << i;
    lit_count += want;
  }
  EXPECT_GT(lit_count, 0u);
  EXPECT_LT(lit_count, pts.size());  // some points shaded, some lit

  // The same first point as WGS84.
  const mapping::GeoPoint g = proj.to_geographic(pts[0]);
  const auto w =
      helio::test::run_cli("query " + f.city.string() + " occupancy " +
                           triple({g.lat_deg, g.lon_deg, g.h_m}) + " --frame wgs84 --json");
  ASSERT_EQ(w.exit_code, 0) << w.output;
  EXPECT_EQ(json::parse(w.out)["occupancy"], o["occupancy"][0]);

  const auto i = helio::test::run_cli("query " + f.city.string() + " info --json");
  ASSERT_EQ(i.exit_code, 0) << i.output;
  EXPECT_EQ(json::parse(i.out)["bundle"]["kind"], "city");
}

TEST(CityCliServe, ServesACityWithItsAtlasOnASocket) {
  const auto& f = city_atlas_fixture();
  helio::test::TempDir tmp("helio_city_serve_");
  const std::string socket = (tmp.path() / "helio.sock").string();
  const std::string city_dir = f.city.string(), atlas_dir = f.atlas.string();
  std::vector<std::string> args = {
      HELIO_CLI_PATH, "serve", city_dir,           "--atlas", atlas_dir,
      "--socket",     socket,  "--max-open-tiles", "2",       "--no-warm"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  ASSERT_EQ(::posix_spawn(&pid, HELIO_CLI_PATH, nullptr, nullptr, argv.data(), environ), 0);
  for (int i = 0; i < 300 && !std::filesystem::exists(socket); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_TRUE(std::filesystem::exists(socket));
  server::test::LineClient c(socket);
  const json info = c.call({{"id", 1}, {"method", "info"}});
  EXPECT_EQ(info["result"]["bundle"]["kind"], "city") << info.dump();
  EXPECT_EQ(info["result"]["bundle"]["tiles"], f.manifest.tiles.size());
  const CityEnvironment city(f.city, f.atlas);
  json pts = json::array();
  std::vector<Eigen::Vector3d> points;
  for (const auto& tile : f.manifest.tiles)
    for (int k = 0; k < 5; ++k) {
      points.emplace_back(tile.bounds.min().x() + 40 + 90.0 * k,
                          tile.bounds.min().y() + 70 + 80.0 * k, tile.origin.h_m + 2 + 6.0 * k);
      pts.push_back({points.back().x(), points.back().y(), points.back().z()});
    }
  const json r = c.call({{"id", 2},
                         {"method", "sunlit"},
                         {"params", {{"points", pts}, {"time", "2026-06-21T10:00:00Z"}}}});
  ASSERT_TRUE(r.contains("result")) << r.dump();
  const auto want = city.sunlit_batch(points, shadow::parse_iso8601("2026-06-21T10:00:00Z"));
  for (std::size_t i = 0; i < points.size(); ++i) EXPECT_EQ(r["result"]["sunlit"][i], want[i]) << i;
  // plan on the served city (docs/protocol.md, "plan on a city"): CRS points in two tiles, the
  // path back in the CRS, its frame the start's tile by the manifest's squares, every vertex
  // free by the server's own occupancy and the ends at the requested points (4 m lattice).
  const auto& t0 = f.manifest.tiles.front();
  const auto& t1 = f.manifest.tiles.back();
  const Eigen::Vector3d a(t0.bounds.center().x(), t0.bounds.center().y(), t0.origin.h_m + 30);
  const Eigen::Vector3d b(t1.bounds.center().x(), t1.bounds.center().y(), t1.origin.h_m + 30);
  const json plan = c.call({{"id", 3},
                            {"method", "plan"},
                            {"params",
                             {{"vehicle",
                               {{"z_min_m", t0.origin.h_m + 8},
                                {"z_max_m", t0.origin.h_m + 48},
                                {"battery_capacity_j", 5e4}}},
                              {"planning", {{"resolution_m", 4}, {"planner", "astar"}}},
                              {"mission",
                               {{"start", {{"crs", {a.x(), a.y(), a.z()}}}},
                                {"goal", {{"crs", {b.x(), b.y(), b.z()}}}},
                                {"departure", "2026-06-21T10:00:00+02:00"}}},
                              {"margin_m", 100}}}});
  ASSERT_TRUE(plan.contains("result")) << plan.dump();
  ASSERT_EQ(plan["result"]["status"], "found") << plan.dump();
  EXPECT_EQ(plan["result"]["frame"]["tile"], t0.id);
  json verts = json::array();
  for (const auto& v : plan["result"]["path"]) verts.push_back(v["position"]);
  const auto at = [&](std::size_t i) {
    return Eigen::Vector3d(verts[i][0], verts[i][1], verts[i][2]);
  };
  EXPECT_LT((at(0) - a).norm(), 4 * std::sqrt(3.0));
  EXPECT_LT((at(verts.size() - 1) - b).norm(), 4 * std::sqrt(3.0));
  const json occ = c.call({{"id", 4}, {"method", "occupancy"}, {"params", {{"points", verts}}}});
  ASSERT_TRUE(occ.contains("result")) << occ.dump();
  for (std::size_t i = 0; i < verts.size(); ++i)
    EXPECT_EQ(occ["result"]["occupancy"][i], "free") << "vertex " << i << " " << verts[i];
  ::kill(pid, SIGTERM);
  int status = 0;
  ::waitpid(pid, &status, 0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
}

}  // namespace
}  // namespace helio::app
