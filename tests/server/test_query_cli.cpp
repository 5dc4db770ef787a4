// `helio query BUNDLE METHOD ...` end to end: a box imported with `helio import`, then the
// raycast, occupied, occupancy and shadow_volume methods from the command line, checked against
// hand geometry, and bad invocations checked for exit code 2 and a message naming the problem.
#include "helio/mapping/units.hpp"
#include "support/cli.hpp"
#include "support/files.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

namespace {

namespace fs = std::filesystem;
using helio::deg_to_rad;

using helio::test::CliRun;
using helio::test::run_cli;

/// A 20 m (x) by 10 m (y) by 15 m box on the ground, imported at 1 m.
class QueryCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = helio::test::make_temp_dir("helio_query_cli_");
    helio::test::write_box_obj(dir_ / "box.obj");
    const CliRun r = run_cli("import " + (dir_ / "box.obj").string() +
                                 " --crs LOCAL --origin 52.5,13.4,30 --resolution 1 --out " +
                                 (dir_ / "bundle").string(),
                             dir_);
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  static std::string bundle() { return (dir_ / "bundle").string(); }
  static fs::path dir_;
};
fs::path QueryCli::dir_;

TEST_F(QueryCli, RaycastHitsTheWestWallAtTheHandDistance) {
  // From (-10, 5, 5) eastward: the wall x = 0 is 10 m away, hit at (0, 5, 5).
  const CliRun r = run_cli("query " + bundle() + " raycast -10 5 5 1 0 0 --json", dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j.at("hit").get<bool>());
  EXPECT_NEAR(j.at("distance_m").get<double>(), 10.0, 1e-6);
  EXPECT_NEAR(j.at("point")[0].get<double>(), 0.0, 1e-6);
  EXPECT_NEAR(j.at("point")[2].get<double>(), 5.0, 1e-6);
  // Pointing away from the box: no hit.
  const CliRun miss = run_cli("query " + bundle() + " raycast -10 5 5 -1 0 0 --json", dir_);
  ASSERT_EQ(miss.exit_code, 0) << miss.err;
  EXPECT_FALSE(nlohmann::json::parse(miss.out).at("hit").get<bool>());
}

TEST_F(QueryCli, OccupiedInsideAndOutsideTheBox) {
  const CliRun r =
      run_cli("query " + bundle() + " occupied 10.5 5.5 7.5 30.5 5.5 7.5 --json", dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto occ = nlohmann::json::parse(r.out).at("occupied");
  ASSERT_EQ(occ.size(), 2u);
  EXPECT_TRUE(occ[0].get<bool>());
  EXPECT_FALSE(occ[1].get<bool>());
}

TEST_F(QueryCli, OccupancyHasThreeStates) {
  // In the box, in the air beside it, far outside the mapped volume.
  const CliRun r =
      run_cli("query " + bundle() + " occupancy 10.5 5.5 7.5 30.5 5.5 7.5 5000 5 7.5 --json", dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out).at("occupancy"),
            nlohmann::json({"occupied", "free", "unknown"}));
}

TEST_F(QueryCli, ShadowVolumeOfTheBoxIsTheClosedForm) {
  const CliRun r = run_cli(
      "query " + bundle() + " shadow_volume 0 --time 2026-06-21T12:00:00+02:00 --json", dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j.at("status").get<std::string>(), "ok");
  EXPECT_TRUE(j.at("closed").get<bool>());
  // The air a box of footprint a x b and height h shades on flat ground: a prism of section
  // h * (h cot e) / 2 over the box's width across the sun, a |cos A| + b |sin A|.
  const double e = deg_to_rad(j.at("sun_elevation_deg").get<double>());
  const double az = deg_to_rad(j.at("sun_azimuth_deg").get<double>());
  const double a = 20, b = 10, h = 15;
  const double want =
      h * h / std::tan(e) / 2 * (a * std::abs(std::cos(az)) + b * std::abs(std::sin(az)));
  EXPECT_NEAR(j.at("volume_m3").get<double>(), want, 1e-6 * want);
}

TEST_F(QueryCli, BadInvocationsExitTwoAndNameTheProblem) {
  const CliRun unknown = run_cli("query " + bundle() + " frobnicate", dir_);
  EXPECT_EQ(unknown.exit_code, 2);
  EXPECT_NE(unknown.err.find("unknown method 'frobnicate'"), std::string::npos) << unknown.err;
  // The list of methods comes from the server's method table.
  for (const char* m : {"hello", "info", "sun", "occupied", "clearance", "sunlit", "solar_power",
                        "raycast", "shadow_volume", "plan"})
    EXPECT_NE(unknown.err.find(m), std::string::npos) << m << ": " << unknown.err;
  const CliRun short_ray = run_cli("query " + bundle() + " raycast 1 2", dir_);
  EXPECT_EQ(short_ray.exit_code, 2);
  EXPECT_NE(short_ray.err.find("raycast"), std::string::npos) << short_ray.err;
  const CliRun no_offset =
      run_cli("query " + bundle() + " shadow_volume 0 --time 2026-06-21T12:00:00", dir_);
  EXPECT_EQ(no_offset.exit_code, 2) << no_offset.err;
  const CliRun missing = run_cli("query " + (dir_ / "no-such-bundle").string() + " info", dir_);
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_NE(missing.err.find("no-such-bundle"), std::string::npos) << missing.err;
}

}  // namespace
