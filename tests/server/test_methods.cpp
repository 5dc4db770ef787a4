// raycast, shadow_volume and plan over real sockets (TCP loopback and a Unix socket), against
// the BoxEnv box and its 12-triangle mesh (city_fixture.hpp): hand values, error replies, and
// a planner run against RemoteEnvironment that gives the in-process path.
#include "box_env.hpp"
#include "city_fixture.hpp"
#include "line_client.hpp"
#include "requests.hpp"
#include "running_server.hpp"

#include "helio/mapping/units.hpp"
#include "helio/planning/plan.hpp"
#include "helio/server/client.hpp"
#include "helio/server/protocol.hpp"
#include "helio/server/server.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <memory>

namespace helio::server {
namespace {

using nlohmann::json;
using namespace test;  // BoxEnv, LineClient, RunningServer, kNoon, kNight, req, ...
namespace ec = error_code;

/// A running server over `env`, with the box city's mesh unless with_city is false.
struct CityServer : test::RunningServer {
  explicit CityServer(const shadow::Environment& env, bool with_city = true)
      : RunningServer(env, {}, with_city ? CityServices{test::box_city()} : CityServices{}) {}
};

TEST(ServerMethods, RaycastHitsRoofAndWallsAtHandDistances) {
  BoxEnv env;
  CityServer s(env);
  LineClient tcp(s.port), unix_client(s.socket);
  for (LineClient* c : {&tcp, &unix_client}) {
    // Straight down onto the roof z = 30 from z = 50: 20 m.
    json r = c->call(req(1, "raycast", {{"origin", {15, 15, 50}}, {"direction", {0, 0, -3}}}));
    ASSERT_TRUE(r.contains("result")) << r.dump();
    EXPECT_TRUE(r["result"]["hit"].get<bool>());
    EXPECT_NEAR(r["result"]["distance_m"].get<double>(), 20.0, 1e-9);
    EXPECT_NEAR(r["result"]["point"][2].get<double>(), 30.0, 1e-9);
    EXPECT_EQ(r["result"]["building"].get<int>(), 0);
    EXPECT_EQ(r["result"]["building_id"], "box");
    // Diagonal onto the west wall x = 10: from (0, 12, 5) along (1, 1, 1)/sqrt(3) the ray
    // reaches x = 10 after 10*sqrt(3) m, at (10, 22, 15)? y = 22 > 20 misses that wall, so
    // use (1, 0.5, 0): x = 10 at u = 10*sqrt(1.25), point (10, 17, 5).
    r = c->call(req(2, "raycast", {{"origin", {0, 12, 5}}, {"direction", {1, 0.5, 0}}}));
    ASSERT_TRUE(r["result"]["hit"].get<bool>()) << r.dump();
    EXPECT_NEAR(r["result"]["distance_m"].get<double>(), 10 * std::sqrt(1.25), 1e-9);
    EXPECT_NEAR(r["result"]["point"][0].get<double>(), 10.0, 1e-9);
    EXPECT_NEAR(r["result"]["point"][1].get<double>(), 17.0, 1e-9);
    // Away from the box, and towards it but stopped short by max_distance_m.
    r = c->call(req(3, "raycast", {{"origin", {0, 15, 5}}, {"direction", {-1, 0, 0}}}));
    EXPECT_FALSE(r["result"]["hit"].get<bool>()) << r.dump();
    r = c->call(req(4, "raycast",
                    {{"origin", {0, 15, 5}}, {"direction", {1, 0, 0}}, {"max_distance_m", 9.5}}));
    EXPECT_FALSE(r["result"]["hit"].get<bool>()) << r.dump();
    r = c->call(req(5, "raycast",
                    {{"origin", {0, 15, 5}}, {"direction", {1, 0, 0}}, {"max_distance_m", 10.5}}));
    EXPECT_TRUE(r["result"]["hit"].get<bool>()) << r.dump();
    // Broken input: error replies, the connection stays usable.
    r = c->call(req(6, "raycast", {{"origin", {0, 15, 5}}, {"direction", {0, 0, 0}}}));
    EXPECT_EQ(error_code_of(r), ec::kInvalidParams);
    r = c->call(req(7, "raycast", {{"origin", {0, 15}}, {"direction", {1, 0, 0}}}));
    EXPECT_EQ(error_code_of(r), ec::kInvalidParams);
    EXPECT_NE(r["error"]["message"].get<std::string>().find("params.origin"), std::string::npos);
    r = c->call(req(8, "raycast",
                    {{"origin", {0, 15, 5}}, {"direction", {1, 0, 0}}, {"max_distance_m", -1}}));
    EXPECT_EQ(error_code_of(r), ec::kInvalidParams);
    r = c->call(req(9, "raycast", {{"origin", {15, 15, 50}}, {"direction", {0, 0, -1}}}));
    EXPECT_EQ(r["id"], 9);
  }
}

TEST(ServerMethods, WithoutACityMeshRaycastAndShadowVolumeAreUnavailable) {
  BoxEnv env;
  CityServer s(env, /*with_city=*/false);
  LineClient c(s.port);
  json r = c.call(req(1, "raycast", {{"origin", {0, 0, 5}}, {"direction", {1, 0, 0}}}));
  EXPECT_EQ(error_code_of(r), ec::kUnavailable) << r.dump();
  r = c.call(req(2, "shadow_volume", {{"building", 0}, {"time", kNoon}}));
  EXPECT_EQ(error_code_of(r), ec::kUnavailable) << r.dump();
  r = c.call(req(3, "occupied", {{"point", {15, 15, 10}}}));
  EXPECT_TRUE(r["result"]["occupied"].get<bool>());
}

TEST(ServerMethods, ShadowVolumeOfTheBoxHasTheHandVolume) {
  BoxEnv env;
  CityServer s(env);
  LineClient c(s.port);
  json r = c.call(req(1, "shadow_volume", {{"building_id", "box"}, {"time", kNoon}}));
  ASSERT_TRUE(r.contains("result")) << r.dump().substr(0, 400);
  const json& v = r["result"];
  EXPECT_EQ(v["status"], "ok");
  EXPECT_TRUE(v["valid"].get<bool>());
  EXPECT_EQ(v["building_id"], "box");
  // Hand value. A box a x b x h on the ground, sun at elevation e and azimuth A (horizontal
  // unit w = (sin A, cos A)): at height z < h the shadow section is the footprint swept
  // along -w by (h - z) cot e, minus the footprint: area (h - z) cot e (a |w_y| + b |w_x|).
  // Integrating z over [0, h]: V = h^2 cot(e) / 2 * (a |cos A| + b |sin A|).
  const shadow::SunPosition sun = env.sun(shadow::parse_iso8601(kNoon));
  const Eigen::Vector3d d = sun.direction_enu.normalized();
  const double e = std::asin(d.z()), az = std::atan2(d.x(), d.y());
  const double expected =
      30.0 * 30.0 / std::tan(e) / 2 * (10 * std::abs(std::cos(az)) + 10 * std::abs(std::sin(az)));
  EXPECT_NEAR(v["volume_m3"].get<double>(), expected, 1e-6 * expected);
  EXPECT_NEAR(v["sun_elevation_deg"].get<double>(), rad_to_deg(e), 1e-9);
  // The mesh: every triangle indexes a vertex; the volume by the divergence theorem over the
  // returned triangles equals the reported one.
  const auto& verts = v["vertices"];
  double vol6 = 0;
  for (const auto& t : v["triangles"]) {
    Eigen::Vector3d p[3];
    for (int k = 0; k < 3; ++k) {
      const std::size_t i = t[k].get<std::size_t>();
      ASSERT_LT(i, verts.size());
      p[k] = {verts[i][0].get<double>(), verts[i][1].get<double>(), verts[i][2].get<double>()};
    }
    vol6 += p[0].dot(p[1].cross(p[2]));
  }
  EXPECT_NEAR(vol6 / 6, expected, 1e-6 * expected);
  // Nothing of the volume lies above the roof or below the ground.
  for (const auto& p : verts) {
    EXPECT_GE(p[2].get<double>(), -1e-9);
    EXPECT_LE(p[2].get<double>(), 30 + 1e-9);
  }

  // A shorter sweep cuts the volume (never more than the untruncated one).
  r = c.call(req(2, "shadow_volume", {{"building", 0}, {"time", kNoon}, {"max_length_m", 5}}));
  ASSERT_TRUE(r.contains("result")) << r.dump().substr(0, 400);
  EXPECT_LT(r["result"]["volume_m3"].get<double>(), expected);
  EXPECT_DOUBLE_EQ(r["result"]["sweep_length_m"].get<double>(), 5.0);
}

TEST(ServerMethods, ShadowVolumeErrorsSayWhy) {
  BoxEnv env;
  CityServer s(env);
  LineClient c(s.socket);
  json r = c.call(req(1, "shadow_volume", {{"building", 0}, {"time", kNight}}));
  EXPECT_EQ(error_code_of(r), ec::kUnavailable) << r.dump();
  EXPECT_NE(r["error"]["message"].get<std::string>().find("below the horizon"), std::string::npos);
  r = c.call(req(2, "shadow_volume", {{"building", 1}, {"time", kNoon}}));
  EXPECT_EQ(error_code_of(r), ec::kInvalidParams);
  r = c.call(req(3, "shadow_volume", {{"building_id", "nope"}, {"time", kNoon}}));
  EXPECT_EQ(error_code_of(r), ec::kInvalidParams);
  EXPECT_NE(r["error"]["message"].get<std::string>().find("nope"), std::string::npos);
  r = c.call(req(4, "shadow_volume", {{"building", 0}, {"building_id", "box"}, {"time", kNoon}}));
  EXPECT_EQ(error_code_of(r), ec::kInvalidParams);
  r = c.call(req(5, "shadow_volume", {{"building", 0}}));
  EXPECT_EQ(error_code_of(r), ec::kInvalidParams);
  r = c.call(req(6, "shadow_volume", {{"building", 0}, {"time", kNoon}, {"max_length_m", 0}}));
  EXPECT_EQ(error_code_of(r), ec::kInvalidParams);
}

json plan_params(const json& start, const json& goal) {
  return {{"name", "box"},
          {"vehicle", {{"z_min_m", 20}, {"z_max_m", 40}, {"speed_mps", 12}}},
          {"planning", {{"planner", "astar"}, {"resolution_m", 10}}},
          {"mission", {{"start", start}, {"goal", goal}, {"departure", kNoon}}}};
}

TEST(ServerMethods, PlanStraightLineHasTheHandLengthAndTime) {
  BoxEnv env;
  CityServer s(env);
  LineClient c(s.port, 30.0);
  // Lattice nodes at -45, -35, ..., 45 (bounds min + resolution / 2): nothing between
  // (-45, -45, 20) and (45, -45, 20), so the path is straight: 90 m at 12 m/s = 7.5 s.
  json r = c.call(req(1, "plan", plan_params({-45, -45, 20}, {45, -45, 20})));
  ASSERT_TRUE(r.contains("result")) << r.dump().substr(0, 400);
  const json& p = r["result"];
  EXPECT_EQ(p["status"], "found") << p["reason"];
  EXPECT_EQ(p["planner"], "astar");
  EXPECT_EQ(p["scenario"], "box");
  EXPECT_NEAR(p["summary"]["path_length_m"].get<double>(), 90.0, 1e-9);
  EXPECT_NEAR(p["summary"]["flight_time_s"].get<double>(), 7.5, 1e-9);
  ASSERT_FALSE(p["path"].empty());
  EXPECT_EQ(p["path"].front()["position"], json({-45.0, -45.0, 20.0}));
  EXPECT_EQ(p["path"].back()["position"], json({45.0, -45.0, 20.0}));
}

TEST(ServerMethods, PlanErrorsNameTheFieldAndOccupiedStartIsAStatus) {
  BoxEnv env;
  CityServer s(env);
  LineClient c(s.port, 30.0);
  // A start inside the box is an outcome (plan status), not a params error.
  json r = c.call(req(1, "plan", plan_params({15, 15, 20}, {45, -45, 20})));
  ASSERT_TRUE(r.contains("result")) << r.dump();
  EXPECT_EQ(r["result"]["status"], "start_occupied");
  EXPECT_NE(r["result"]["reason"].get<std::string>().find("inside a building"), std::string::npos);
  json v = plan_params({-45, -45, 20}, {45, -45, 20});
  v["vehicle"] = {{"speed_mps", -1}};
  r = c.call(req(6, "plan", v));
  EXPECT_EQ(error_code_of(r), ec::kInvalidParams);
  EXPECT_NE(r["error"]["message"].get<std::string>().find("params: vehicle.speed_mps: must be"),
            std::string::npos)
      << r.dump();
  json p = plan_params({-45, -45, 20}, {45, -45, 20});
  p["city"] = "/etc";  // clients cannot name files
  r = c.call(req(2, "plan", p));
  EXPECT_EQ(error_code_of(r), ec::kInvalidParams);
  EXPECT_NE(r["error"]["message"].get<std::string>().find("params.city"), std::string::npos);
  p = plan_params({-45, -45, 20}, {45, -45, 20});
  p["planning"]["planner"] = "teleport";
  r = c.call(req(3, "plan", p));
  EXPECT_EQ(error_code_of(r), ec::kInvalidParams);
  EXPECT_NE(r["error"]["message"].get<std::string>().find("teleport"), std::string::npos);
  p = plan_params({-45, -45, 20}, {45, -45, 20});
  p["mission"].erase("departure");
  r = c.call(req(4, "plan", p));
  EXPECT_EQ(error_code_of(r), ec::kInvalidParams);
  r = c.call(req(5, "occupied", {{"point", {0, 0, 10}}}));
  EXPECT_FALSE(r["result"]["occupied"].get<bool>());
  // A tiled city's {"crs": ...} points are for scenario files, not the served environment.
  r = c.call(req(7, "plan", plan_params({{"crs", {1, 2, 3}}}, {45, -45, 20})));
  EXPECT_EQ(error_code_of(r), ec::kInvalidParams);
  EXPECT_NE(r["error"]["message"].get<std::string>().find("params.mission.start: 'crs' positions"),
            std::string::npos)
      << r.dump();
}

TEST(ServerMethods, PlannerOverRemoteEnvironmentGivesTheInProcessPath) {
  BoxEnv env;
  CityServer s(env);
  planning::PlanRequest rq;
  rq.start = {-45, 15, 20};  // the box stands between start and goal at layers 20 and 30
  rq.goal = {45, 15, 20};
  rq.departure = shadow::parse_iso8601(kNoon);
  rq.vehicle.z_min_m = 20;
  rq.vehicle.z_max_m = 40;
  rq.resolution_m = 10;
  for (const char* planner : {"astar", "energy_optimal"}) {
    rq.planner = planner;
    const planning::PlanResult local = planning::plan(env, rq);
    RemoteEnvironment remote("127.0.0.1:" + std::to_string(s.port));
    const planning::PlanResult over = planning::plan(remote, rq);
    ASSERT_EQ(local.status, planning::PlanStatus::Found) << planner << ": " << local.reason;
    ASSERT_EQ(over.status, local.status) << planner;
    ASSERT_EQ(over.path.size(), local.path.size()) << planner;
    for (std::size_t i = 0; i < local.path.size(); ++i) {
      EXPECT_EQ(over.path[i].position, local.path[i].position) << planner << " vertex " << i;
      EXPECT_EQ(over.path[i].sunlit, local.path[i].sunlit) << planner << " vertex " << i;
      EXPECT_DOUBLE_EQ(over.path[i].battery_j, local.path[i].battery_j)
          << planner << " vertex " << i;
      // No vertex inside the box (independent slab check of BoxEnv).
      EXPECT_FALSE(env.occupied(local.path[i].position));
    }
    EXPECT_DOUBLE_EQ(over.metrics.net_energy_j, local.metrics.net_energy_j) << planner;
    // The detour around the box is longer than the straight 90 m.
    EXPECT_GT(local.metrics.path_length_m, 90.0 + 1e-6) << planner;
  }
}

}  // namespace
}  // namespace helio::server
