// Missions across a tiled city (CityMissionEnvironment, app::load_world on "city": {"city": DIR},
// docs/city.md "Planning on a city") on a real city: two Berlin LoD2 files as 500 m tiles at
// 4 m voxels with a city atlas (city_atlas_fixture.hpp). Truths: the frame tile's own bundle
// and atlas unit opened here as a single-bundle LocalEnvironment (the mission planned on one
// bundle), and PROJ through mapping::Georeference for points in other tiles.
#include "app/city_atlas_fixture.hpp"

#include "helio/app/city_environment.hpp"
#include "helio/app/world.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/mapping/georeference.hpp"
#include "helio/planning/plan.hpp"
#include "helio/planning/scenario.hpp"
#include "helio/server/protocol.hpp"
#include "helio/shadow/local_environment.hpp"
#include "support/cli.hpp"

#include <gtest/gtest.h>
#include <proj.h>
#include <nlohmann/json.hpp>

#include <fstream>
#include <iostream>
#include <map>
#include <random>

namespace helio::app {
namespace {

namespace fs = std::filesystem;
using test::city_atlas_fixture;
using test::CityAtlasFixture;

/// 2026-06-21T08:30Z: in the first atlas unit (slots 08:00 and 10:00, answering 07:00..11:00).
constexpr double kDepartureUnixS = test::kFixtureStartUnixS + 1800;

WorldUse mission_use() {
  WorldUse use;
  use.departure = shadow::UtcTime{kDepartureUnixS};
  return use;
}

std::shared_ptr<const CityEnvironment> open_city(const CityAtlasFixture& f) {
  CityEnvironmentOptions o;
  o.use = mission_use();
  return std::make_shared<const CityEnvironment>(f.city, f.atlas, o);
}

/// The tile owning the most buildings (the frame of the single-tile missions).
std::size_t busiest_tile(const mapping::CityManifest& m) {
  std::size_t best = 0;
  for (std::size_t i = 0; i < m.tiles.size(); ++i)
    if (m.tiles[i].buildings > m.tiles[best].buildings) best = i;
  return best;
}

/// A LocalEnvironment seen through a smaller box: the single bundle planned on the same box.
class BoxedEnvironment final : public shadow::Environment {
 public:
  BoxedEnvironment(const shadow::Environment& env, const Eigen::AlignedBox3d& box)
      : env_(env), box_(env.bounds().intersection(box)) {}
  Eigen::AlignedBox3d bounds() const override { return box_; }
  shadow::Occupancy occupancy(const Eigen::Vector3d& p) const override { return env_.occupancy(p); }
  double clearance(const Eigen::Vector3d& p) const override { return env_.clearance(p); }
  bool sunlit(const Eigen::Vector3d& p, shadow::UtcTime t) const override {
    return env_.sunlit(p, t);
  }
  double solar_power(const shadow::Pose& pose, shadow::UtcTime t) const override {
    return env_.solar_power(pose, t);
  }
  shadow::SunPosition sun(shadow::UtcTime t) const override { return env_.sun(t); }

 private:
  const shadow::Environment& env_;
  Eigen::AlignedBox3d box_;
};

planning::PlanRequest mission_request(const Eigen::Vector3d& start, const Eigen::Vector3d& goal,
                                      const std::string& planner) {
  planning::PlanRequest r;
  r.start = start;
  r.goal = goal;
  r.departure = shadow::UtcTime{kDepartureUnixS};
  r.vehicle.z_min_m = 8;
  r.vehicle.z_max_m = 48;
  r.vehicle.battery_capacity_j = 50'000;
  r.resolution_m = 4;
  r.planner = planner;
  r.time_model = planning::TimeModel::Static;
  return r;
}

void expect_same_mission(const planning::PlanResult& city, const planning::PlanResult& bundle) {
  ASSERT_EQ(city.status, planning::PlanStatus::Found) << city.reason;
  ASSERT_EQ(bundle.status, planning::PlanStatus::Found) << bundle.reason;
  const auto rel = [](double a, double b) { return std::abs(a - b) / std::max(1.0, std::abs(b)); };
  EXPECT_LE(rel(city.metrics.path_length_m, bundle.metrics.path_length_m), 1e-9);
  EXPECT_LE(rel(city.metrics.net_energy_j, bundle.metrics.net_energy_j), 1e-9);
  EXPECT_LE(rel(city.metrics.time_in_shadow_s, bundle.metrics.time_in_shadow_s), 1e-9);
  EXPECT_EQ(city.metrics.feasible, bundle.metrics.feasible);
  ASSERT_EQ(city.path.size(), bundle.path.size());
  for (std::size_t i = 0; i < city.path.size(); ++i)
    EXPECT_LE((city.path[i].position - bundle.path[i].position).norm(), 1e-9);
}

// The frame tile's square in its own frame is about [-250, 250]^2; the planning box keeps 10 m
// from its edges, so every lattice node is in that tile. Both lattices are laid over the same
// box (its min is their common corner), so their nodes coincide.
TEST(CityMission, InsideTheFrameTileEqualsTheMissionOnItsBundle) {
  const auto& f = city_atlas_fixture();
  const std::size_t frame = busiest_tile(f.manifest);
  const mapping::CityTile& tile = f.manifest.tiles[frame];
  const Eigen::AlignedBox3d box(Eigen::Vector3d(-238, -238, -50), Eigen::Vector3d(238, 238, 300));
  const CityMissionEnvironment city(open_city(f), frame, box);

  auto bundle = std::make_shared<mapping::CityBundle>(mapping::load_bundle(f.city / tile.file));
  const shadow::CityAtlasUnit* unit = nullptr;
  for (const auto& u : f.atlas_manifest.units)
    if (u.tile_id == tile.id && u.first_slot == 0) unit = &u;
  ASSERT_NE(unit, nullptr);
  auto atlas = shadow::Atlas::open(f.atlas / unit->file);
  const auto o = environment_options(bundle->occupancy->bounds(), &atlas, mission_use(),
                                     shadow::ShadowMode::atlas);
  const shadow::LocalEnvironment local(bundle, o, std::move(atlas));
  const BoxedEnvironment single(local, box);
  ASSERT_TRUE(city.bounds().min().head<2>().isApprox(single.bounds().min().head<2>(), 0));

  // Corner to corner of the box, and a shorter diagonal through the buildings.
  const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> missions{
      {{-230, -230, 20}, {230, 230, 20}}, {{-200, 150, 12}, {180, -120, 40}}};
  for (const auto& [s, g] : missions)
    for (const char* planner : {"astar", "energy_optimal"}) {
      SCOPED_TRACE(std::string(planner));
      const auto req = mission_request(s, g, planner);
      expect_same_mission(planning::plan(city, req), planning::plan(single, req));
    }
}

/// A frame point in the tile that owns it by PROJ (frame -> WGS 84 -> CRS), and its position
/// in that tile's frame; nullopt outside the city. PROJ objects made once (they are slow).
struct ProjPoint {
  std::size_t tile;
  Eigen::Vector3d local;
};
class ByProj {
 public:
  ByProj(const CityAtlasFixture& f, const mapping::GeoPoint& frame)
      : f_(f), frame_("EPSG:4326", frame), to_crs_("EPSG:4326", f.manifest.crs) {
    for (const auto& t : f.manifest.tiles) tiles_.emplace_back(f.manifest.crs, t.origin);
  }
  std::optional<ProjPoint> operator()(const Eigen::Vector3d& p) const {
    const mapping::GeoPoint g = frame_.local_to_geographic(p);
    const Eigen::Vector3d crs = to_crs_(g);
    for (std::size_t i = 0; i < f_.manifest.tiles.size(); ++i) {
      const auto& b = f_.manifest.tiles[i].bounds;
      if (crs.x() >= b.min().x() && crs.x() < b.max().x() && crs.y() >= b.min().y() &&
          crs.y() < b.max().y())
        return ProjPoint{i, tiles_[i].to_local(crs)};
    }
    return std::nullopt;
  }
  /// The frame point's CRS position by PROJ (the height is the ellipsoidal height).
  Eigen::Vector3d crs(const Eigen::Vector3d& p) const {
    return to_crs_(frame_.local_to_geographic(p));
  }

 private:
  /// WGS 84 -> the city's CRS by PROJ (EPSG:4326 latitude, longitude order; height kept).
  struct ToCrs {
    ToCrs(const std::string& from, const std::string& to) {
      ctx = proj_context_create();
      pj = proj_create_crs_to_crs(ctx, from.c_str(), to.c_str(), nullptr);
    }
    ~ToCrs() {
      proj_destroy(pj);
      proj_context_destroy(ctx);
    }
    Eigen::Vector3d operator()(const mapping::GeoPoint& g) const {
      const PJ_COORD r = proj_trans(pj, PJ_FWD, proj_coord(g.lat_deg, g.lon_deg, 0, 0));
      return {r.v[0], r.v[1], g.h_m};
    }
    PJ_CONTEXT* ctx;
    PJ* pj;
  };
  const CityAtlasFixture& f_;
  mapping::Georeference frame_;
  ToCrs to_crs_;
  std::vector<mapping::Georeference> tiles_;
};

TEST(CityMission, AcrossTilesEveryAnswerIsTheOwningTilesAtTheProjPosition) {
  const auto& f = city_atlas_fixture();
  const auto city = open_city(f);
  const std::size_t frame = busiest_tile(f.manifest);
  const CityMissionEnvironment env(city, frame);
  std::vector<std::shared_ptr<const shadow::LocalEnvironment>> tiles;
  for (std::size_t i = 0; i < f.manifest.tiles.size(); ++i)
    tiles.push_back(city->tile_environment(i, shadow::UtcTime{kDepartureUnixS}));
  std::mt19937_64 rng(11);
  const Eigen::AlignedBox3d b = env.bounds();
  std::uniform_real_distribution<double> ux(b.min().x(), b.max().x()), uy(b.min().y(), b.max().y()),
      uz(-5, 60);
  std::size_t compared = 0, other_tiles = 0, occupied = 0;
  const shadow::UtcTime t{kDepartureUnixS};
  const ByProj by_proj(f, f.manifest.tiles[frame].origin);
  for (int k = 0; k < 3000; ++k) {
    const Eigen::Vector3d p(ux(rng), uy(rng), uz(rng));
    const auto truth = by_proj(p);
    if (!truth) {
      EXPECT_EQ(env.occupancy(p), shadow::Occupancy::unknown);
      continue;
    }
    // Skip points within 1 mm of a voxel face or a shadow-cell edge (the fits are within 1 mm).
    const auto& te = *tiles[truth->tile];
    bool stable = true;
    for (int a = 0; a < 3 && stable; ++a)
      for (const double d : {-1e-3, 1e-3}) {
        Eigen::Vector3d q = truth->local;
        q[a] += d;
        stable = stable && te.occupancy(q) == te.occupancy(truth->local) &&
                 te.sunlit(q, t) == te.sunlit(truth->local, t);
      }
    if (!stable) continue;
    ++compared;
    other_tiles += truth->tile != frame;
    occupied += te.occupancy(truth->local) == shadow::Occupancy::occupied;
    EXPECT_EQ(env.occupancy(p), te.occupancy(truth->local)) << p.transpose();
    EXPECT_EQ(env.sunlit(p, t), te.sunlit(truth->local, t)) << p.transpose();
    const auto crs = env.to_crs(p);
    ASSERT_TRUE(crs);
  }
  EXPECT_GT(compared, 2000u);
  EXPECT_GT(other_tiles, 1000u);
  EXPECT_GT(occupied, 20u);
}

/// The south-west and north-east tiles (smallest and largest corner easting + northing).
std::pair<std::size_t, std::size_t> corner_tiles(const mapping::CityManifest& m) {
  std::size_t sw = 0, ne = 0;
  for (std::size_t i = 0; i < m.tiles.size(); ++i) {
    const double c = m.tiles[i].bounds.min().sum();
    if (c < m.tiles[sw].bounds.min().sum()) sw = i;
    if (c > m.tiles[ne].bounds.min().sum()) ne = i;
  }
  return {sw, ne};
}

// A long flight (about 20 minutes at 1 m/s) across the city, departing 10:50, ten minutes
// before the atlas's second unit takes over (11:00): the search freezes the sun at departure
// (TimeModel::Static), and plan() evaluates the path at the times the vehicle is there. Truth:
// each waypoint's sunlit from the atlas unit the test picks itself for its time, opened here
// from the unit's file, at the PROJ position in the owning tile.
TEST(CityMission, ALongFlightSeesTheShadowsOfTheTimesItIsThere) {
  const auto& f = city_atlas_fixture();
  const auto city = open_city(f);
  const auto [sw, ne] = corner_tiles(f.manifest);
  const CityMissionEnvironment env(city, sw);
  const auto to_frame = [&](std::size_t t) {
    const auto& tile = f.manifest.tiles[t];
    return env.from_crs({tile.bounds.center().x(), tile.bounds.center().y(), tile.origin.h_m + 9});
  };
  const double departure = test::kFixtureStartUnixS + 2 * 3600 + 50 * 60;  // 10:50
  // astar_heap: of the equally short lattice paths it returns one that passes shadows that
  // move between the two units' slots, which the check below needs (astar's own dive among equal f
  // picks a path that flies lit streets at both times, so evaluating at departure would not fail
  // there).
  auto req = mission_request(to_frame(sw), to_frame(ne), "astar_heap");
  req.departure = shadow::UtcTime{departure};
  req.vehicle.speed_mps = 1.0;
  req.vehicle.battery_capacity_j = 200'000;

  const planning::PlanResult r = planning::plan(env, req);
  ASSERT_EQ(r.status, planning::PlanStatus::Found) << r.reason;
  EXPECT_GT(r.metrics.flight_time_s, 15 * 60.0);

  std::map<std::pair<std::size_t, std::size_t>, std::unique_ptr<shadow::LocalEnvironment>> units;
  const auto unit_env = [&](std::size_t tile, double t) -> const shadow::LocalEnvironment& {
    const auto& am = f.atlas_manifest;
    for (std::size_t u = 0; u < am.units.size(); ++u) {
      const auto& unit = am.units[u];
      const double t0 = am.slot_times[unit.first_slot].unix_s - am.step_s / 2;
      const double t1 = am.slot_times[unit.first_slot + unit.slot_count - 1].unix_s + am.step_s / 2;
      if (unit.tile_id != f.manifest.tiles[tile].id || t < t0 || t > t1) continue;
      auto& e = units[{tile, u}];
      if (!e) {
        auto bundle = std::make_shared<mapping::CityBundle>(
            mapping::load_bundle(f.city / f.manifest.tiles[tile].file));
        auto atlas = shadow::Atlas::open(f.atlas / unit.file);
        const auto o = environment_options(bundle->occupancy->bounds(), &atlas, mission_use(),
                                           shadow::ShadowMode::atlas);
        e = std::make_unique<shadow::LocalEnvironment>(bundle, o, std::move(atlas));
      }
      return *e;
    }
    throw std::runtime_error("no unit for the time");
  };
  std::size_t after_switch = 0, differs_from_departure = 0;
  const ByProj by_proj(f, f.manifest.tiles[sw].origin);
  for (const auto& w : r.path) {
    const auto truth = by_proj(w.position);
    ASSERT_TRUE(truth);
    const double t = departure + w.time_s;
    const bool lit = unit_env(truth->tile, t).sunlit(truth->local, shadow::UtcTime{t});
    EXPECT_EQ(w.sunlit, lit) << "at " << w.time_s << " s, " << w.position.transpose();
    after_switch += t > test::kFixtureStartUnixS + 3 * 3600;
    differs_from_departure +=
        lit != unit_env(truth->tile, departure).sunlit(truth->local, shadow::UtcTime{departure});
  }
  std::cout << r.path.size() << " waypoints, " << after_switch << " after 11:00, "
            << differs_from_departure << " lit otherwise at departure\n";
  EXPECT_GT(after_switch, 0u);
  EXPECT_GT(differs_from_departure, 0u);  // the times matter: evaluating at departure fails
}

/// A scenario file on the fixture city; `start`/`goal` as JSON.
fs::path write_scenario(const fs::path& dir, const std::string& name, const nlohmann::json& city,
                        const nlohmann::json& start, const nlohmann::json& goal,
                        const std::string& planner = "astar",
                        const std::string& departure = "2026-06-21T08:30:00Z",
                        double max_flight_time_s = 0) {
  nlohmann::json s{{"name", name},
                   {"city", city},
                   {"vehicle", {{"z_min_m", 8}, {"z_max_m", 48}, {"battery_capacity_j", 50000}}},
                   {"planning", {{"resolution_m", 4}, {"planner", planner}}},
                   {"mission", {{"start", start}, {"goal", goal}, {"departure", departure}}}};
  if (max_flight_time_s > 0) s["planning"]["max_flight_time_s"] = max_flight_time_s;
  const fs::path file = dir / (name + ".json");
  std::ofstream(file) << s.dump(2);
  return file;
}

/// CRS points of the city: the centre of a tile's square at the tile's ground + dz.
nlohmann::json crs_at(const mapping::CityTile& t, double dx, double dy, double dz) {
  const Eigen::Vector2d c = t.bounds.center();
  return {{"crs", {c.x() + dx, c.y() + dy, t.origin.h_m + dz}}};
}

TEST(CityMission, ScenarioAcrossTilesPlansInTheStartTilesFrame) {
  const auto& f = city_atlas_fixture();
  helio::test::TempDir dir("helio_city_mission_");
  // From the south-west tile's centre to the north-east tile's, 150 m of margin.
  const auto [sw, ne] = corner_tiles(f.manifest);
  ASSERT_NE(sw, ne);
  const nlohmann::json city{
      {"city", f.city.string()}, {"atlas", f.atlas.string()}, {"margin_m", 150}};
  const auto& ts = f.manifest.tiles[sw];
  const auto& tg = f.manifest.tiles[ne];
  const fs::path file =
      write_scenario(dir.path(), "across", city, crs_at(ts, 10, 10, 30), crs_at(tg, -10, -10, 30));
  const auto sc = planning::load_mission_scenario(file);
  const auto world = load_world(sc);
  ASSERT_TRUE(world.origin);
  EXPECT_DOUBLE_EQ(world.origin->lat_deg, ts.origin.lat_deg);
  const planning::PlanRequest req = make_request(sc, world);
  // The start tile's frame has its origin at the square's centre, turned from the CRS's grid
  // by the meridian convergence and scaled by the projection's scale factor (< 1e-3 here).
  EXPECT_NEAR(req.start.head<2>().norm(), std::sqrt(200.0), 0.015);
  EXPECT_NEAR(req.start.z(), 30, 0.05);
  const auto* env = dynamic_cast<const CityMissionEnvironment*>(world.env.get());
  ASSERT_NE(env, nullptr);
  // The planning box: start and goal grown by 150 m.
  EXPECT_NEAR(env->bounds().min().x(), std::min(req.start.x(), req.goal.x()) - 150, 1e-9);
  EXPECT_NEAR(env->bounds().max().y(), std::max(req.start.y(), req.goal.y()) + 150, 1e-9);
  const planning::PlanResult r = planning::plan(*world.env, req);
  ASSERT_EQ(r.status, planning::PlanStatus::Found) << r.reason;
  EXPECT_GE(r.metrics.path_length_m, (req.goal - req.start).norm() - 8);
  // The plots' world: the box of the path grown by kCityPlotMarginM (inside the planning box).
  Eigen::AlignedBox3d path_box;
  for (const auto& w : r.path) path_box.extend(w.position);
  const auto plots = plot_world(world, {r});
  const Eigen::AlignedBox3d pb = plots.env->bounds();
  EXPECT_NEAR(pb.min().x(),
              std::max(env->bounds().min().x(), path_box.min().x() - kCityPlotMarginM), 1e-9);
  EXPECT_NEAR(pb.max().y(),
              std::min(env->bounds().max().y(), path_box.max().y() + kCityPlotMarginM), 1e-9);
  EXPECT_LT(pb.sizes().x(), path_box.sizes().x() + 2 * kCityPlotMarginM + 1e-9);
  // Every waypoint is free in the tile that owns it by PROJ.
  const auto cityenv = open_city(f);
  const ByProj by_proj(f, ts.origin);
  for (const auto& w : r.path) {
    const auto truth = by_proj(w.position);
    ASSERT_TRUE(truth);
    EXPECT_NE(cityenv->tile_environment(truth->tile, shadow::UtcTime{})->occupancy(truth->local),
              shadow::Occupancy::occupied);
  }

  // Through the program: the same mission, summary and path written.
  const auto run =
      helio::test::run_cli("plan " + file.string() + " --out " + (dir.path() / "out").string());
  ASSERT_EQ(run.exit_code, 0) << run.output;
  std::ifstream in(dir.path() / "out" / "summary.json");
  const auto summary = nlohmann::json::parse(in);
  EXPECT_NEAR(summary["summary"]["path_length_m"].get<double>(), r.metrics.path_length_m, 1e-6);
}

/// The server's `plan` on a city (`helio serve CITY`: CityServices::mission_frame =
/// city_mission_frames): the same request a scenario file makes, sent as served CRS points
/// and CRS heights. Truths: the scenario planned in-process (load_world) with the band PROJ
/// puts at the mission's midpoint, and PROJ taking the frame path back to the CRS.
class CityServerPlan : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto& f = city_atlas_fixture();
    city_ = open_city(f);
    server::CityServices services;
    services.from_wgs84 = [c = city_](const Eigen::Vector3d& g) { return c->from_wgs84(g); };
    services.mission_frame = city_mission_frames(city_);
    server::Limits limits;
    limits.max_plan_time_s = limits.max_request_time_s = 600;  // no machine-load dependence
    dispatcher_.emplace(*city_, city_->info(), limits, "", services);
  }
  nlohmann::json call(const nlohmann::json& params) const {
    server::Dispatcher::Session session;
    const auto out = dispatcher_->handle(
        nlohmann::json{{"id", 1}, {"method", "plan"}, {"params", params}}.dump(), session);
    return nlohmann::json::parse(out.reply);
  }
  static nlohmann::json params(const nlohmann::json& start, const nlohmann::json& goal,
                               double z_min, double z_max, const std::string& departure) {
    return {{"vehicle", {{"z_min_m", z_min}, {"z_max_m", z_max}, {"battery_capacity_j", 50000}}},
            {"planning", {{"resolution_m", 4}, {"planner", "astar"}}},
            {"mission", {{"start", start}, {"goal", goal}, {"departure", departure}}},
            {"margin_m", 150}};
  }
  std::shared_ptr<const CityEnvironment> city_;
  std::optional<server::Dispatcher> dispatcher_;
};

TEST_F(CityServerPlan, AcrossTilesItIsTheScenarioPlanWithItsPathInTheCrs) {
  const auto& f = city_atlas_fixture();
  const auto [sw, ne] = corner_tiles(f.manifest);
  ASSERT_NE(sw, ne);
  const auto& ts = f.manifest.tiles[sw];
  const nlohmann::json start = crs_at(ts, 10, 10, 30),
                       goal = crs_at(f.manifest.tiles[ne], -10, -10, 30);
  const double z_min = ts.origin.h_m + 8, z_max = ts.origin.h_m + 48;  // CRS heights
  const auto reply = call(params(start, goal, z_min, z_max, "2026-06-21T08:30:00Z"));
  ASSERT_TRUE(reply.contains("result")) << reply.dump();
  const auto& res = reply["result"];
  ASSERT_EQ(res["status"], "found") << res.dump();
  EXPECT_EQ(res["frame"]["crs"], f.manifest.crs);
  EXPECT_EQ(res["frame"]["tile"], ts.id);

  // The scenario: the band in the frame's heights at the midpoint of start and goal, by PROJ.
  const mapping::Georeference frame(f.manifest.crs, ts.origin);
  const Eigen::Vector3d s_crs(start["crs"][0], start["crs"][1], start["crs"][2]);
  const Eigen::Vector3d g_crs(goal["crs"][0], goal["crs"][1], goal["crs"][2]);
  const Eigen::Vector3d mid = 0.5 * (s_crs + g_crs);
  helio::test::TempDir dir("helio_city_server_plan_");
  nlohmann::json sc_json = params(start, goal, 0, 0, "2026-06-21T08:30:00Z");
  sc_json.erase("margin_m");
  sc_json["name"] = "across";
  sc_json["city"] = {{"city", f.city.string()}, {"atlas", f.atlas.string()}, {"margin_m", 150}};
  sc_json["vehicle"]["z_min_m"] = frame.to_local({mid.x(), mid.y(), z_min}).z();
  sc_json["vehicle"]["z_max_m"] = frame.to_local({mid.x(), mid.y(), z_max}).z();
  const fs::path file = dir.path() / "across.json";
  std::ofstream(file) << sc_json.dump(2);
  const auto sc = planning::load_mission_scenario(file);
  const auto world = load_world(sc);
  const planning::PlanResult r = planning::plan(*world.env, make_request(sc, world));
  ASSERT_EQ(r.status, planning::PlanStatus::Found) << r.reason;
  ASSERT_EQ(res["path"].size(), r.path.size());
  for (const char* k : {"path_length_m", "net_energy_j", "flight_time_s", "time_in_shadow_s"})
    EXPECT_NEAR(res["summary"][k].get<double>(), nlohmann::json(r.metrics)[k].get<double>(), 1e-6)
        << k;
  // Every vertex: the in-process frame vertex taken to the CRS by PROJ, within the fits' 1 cm.
  const ByProj by_proj(f, ts.origin);
  for (std::size_t i = 0; i < r.path.size(); ++i) {
    const auto& p = res["path"][i]["position"];
    const Eigen::Vector3d served(p[0], p[1], p[2]);
    EXPECT_LT((served - by_proj.crs(r.path[i].position)).norm(), 0.01) << "vertex " << i;
    EXPECT_EQ(res["path"][i]["sunlit"].get<bool>(), r.path[i].sunlit) << "vertex " << i;
  }
  // The ends are the requested points, snapped to the 4 m lattice.
  const auto end_at = [&](std::size_t i) {
    const auto& p = res["path"][i]["position"];
    return Eigen::Vector3d(p[0], p[1], p[2]);
  };
  EXPECT_LT((end_at(0) - s_crs).norm(), 4 * std::sqrt(3.0));
  EXPECT_LT((end_at(res["path"].size() - 1) - g_crs).norm(), 4 * std::sqrt(3.0));
}

// Start and goal on the band's floor in CRS heights: the frame's heights drift from the CRS's
// by the Earth's curvature (a few centimetres here), so the band converted at the midpoint
// alone would leave the far end below it; the server widens it to hold both.
TEST_F(CityServerPlan, EndsOnTheBandsFloorAreInTheBand) {
  const auto& f = city_atlas_fixture();
  const auto [sw, ne] = corner_tiles(f.manifest);
  const auto& ts = f.manifest.tiles[sw];
  const double z_min = ts.origin.h_m + 30, z_max = ts.origin.h_m + 60;
  const nlohmann::json start = crs_at(ts, 10, 10, 30),
                       goal = crs_at(f.manifest.tiles[ne], -10, -10, 30);
  const auto reply = call(params(start, goal, z_min, z_max, "2026-06-21T08:30:00Z"));
  ASSERT_TRUE(reply.contains("result")) << reply.dump();
  EXPECT_EQ(reply["result"]["status"], "found") << reply["result"]["reason"];
  // And the drift is real: the goal's frame height by PROJ is below the band PROJ gives at
  // the midpoint.
  const mapping::Georeference frame(f.manifest.crs, ts.origin);
  const Eigen::Vector3d s(start["crs"][0], start["crs"][1], start["crs"][2]);
  const Eigen::Vector3d g(goal["crs"][0], goal["crs"][1], goal["crs"][2]);
  const Eigen::Vector3d mid = 0.5 * (s + g);
  EXPECT_LT(frame.to_local(g).z(), frame.to_local({mid.x(), mid.y(), z_min}).z() - 0.005);
}

TEST_F(CityServerPlan, BadRequestsAreInvalidParamsNamingTheField) {
  const auto& f = city_atlas_fixture();
  const auto& t = f.manifest.tiles.front();
  const double h = t.origin.h_m;
  const auto refused = [&](const nlohmann::json& p, const std::string& needle) {
    const auto reply = call(p);
    ASSERT_TRUE(reply.contains("error")) << reply.dump();
    EXPECT_EQ(reply["error"]["code"], -32602) << reply.dump();
    EXPECT_NE(reply["error"]["message"].get<std::string>().find(needle), std::string::npos)
        << reply.dump();
  };
  const std::string dep = "2026-06-21T08:30:00Z";
  refused(params(nlohmann::json::array({0, 0, 30}), crs_at(t, 10, 0, 30), h + 8, h + 48, dep),
          "params.mission.start: local metres [x, y, z] are not a position in a served city");
  refused(params(crs_at(t, 0, 0, 30), crs_at(t, 0, 1e5, 30), h + 8, h + 48, dep),
          "params.mission: goal (");
  // The atlas answers 07:00 .. 15:00 (slots 08:00 .. 14:00, 2 h apart).
  refused(params(crs_at(t, 0, 0, 30), crs_at(t, 10, 0, 30), h + 8, h + 48, "2026-06-21T16:00:00Z"),
          "params.mission: departure: the flight from 2026-06-21T16:00:00Z");
  auto p = params(crs_at(t, 0, 0, 30), crs_at(t, 10, 0, 30), h + 8, h + 48, dep);
  p["margin_m"] = -1;
  refused(p, "params.margin_m: must be in [0, ");
  p["margin_m"] = 1e9;
  refused(p, "params.margin_m: must be in [0, ");
  // A served bundle (no mission frames) refuses margin_m.
  const server::Dispatcher bundle_like(*city_, std::nullopt, server::Limits{});
  server::Dispatcher::Session session;
  p["margin_m"] = 10;
  const auto out = nlohmann::json::parse(
      bundle_like
          .handle(nlohmann::json{{"id", 1}, {"method", "plan"}, {"params", p}}.dump(), session)
          .reply);
  EXPECT_NE(out["error"]["message"].get<std::string>().find("params.margin_m: only for a plan"),
            std::string::npos)
      << out.dump();
}

void expect_input_error(const fs::path& file, const std::string& needle) {
  try {
    const auto sc = planning::load_mission_scenario(file);
    (void)load_world(sc);
    ADD_FAILURE() << "no error for " << file;
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(file.string()), std::string::npos) << e.what();
  }
}

TEST(CityMission, BadInputIsAClearError) {
  const auto& f = city_atlas_fixture();
  helio::test::TempDir dir("helio_city_mission_bad_");
  const auto& t = f.manifest.tiles.front();
  const nlohmann::json city{{"city", f.city.string()}};
  expect_input_error(
      write_scenario(dir.path(), "nocity", {{"city", (dir.path() / "nope").string()}},
                     crs_at(t, 0, 0, 30), crs_at(t, 10, 0, 30)),
      "field 'city.city': no city at");
  expect_input_error(
      write_scenario(dir.path(), "outside", city, crs_at(t, 0, 1e5, 30), crs_at(t, 10, 0, 30)),
      "mission.start: (");
  expect_input_error(write_scenario(dir.path(), "goal_outside", city, crs_at(t, 0, 0, 30),
                                    {{"lat", 10.0}, {"lon", 10.0}, {"h", 0.0}}),
                     "mission.goal: (");
  expect_input_error(write_scenario(dir.path(), "local", city, nlohmann::json::array({0, 0, 30}),
                                    crs_at(t, 10, 0, 30)),
                     "mission.start: local metres [x, y, z] are not a position in a tiled city");
  // Long flights on the atlas (slots 08:00 .. 14:00, 2 h apart: it answers 07:00 .. 15:00).
  const nlohmann::json with_atlas{{"city", f.city.string()}, {"atlas", f.atlas.string()}};
  expect_input_error(write_scenario(dir.path(), "late", with_atlas, crs_at(t, 0, 0, 30),
                                    crs_at(t, 10, 0, 30), "astar", "2026-06-21T16:00:00Z", 600),
                     "mission.departure: the flight from 2026-06-21T16:00:00Z");
  expect_input_error(write_scenario(dir.path(), "long", with_atlas, crs_at(t, 0, 0, 30),
                                    crs_at(t, 10, 0, 30), "astar", "2026-06-21T14:30:00Z", 3600),
                     "leaves the city atlas's time range 2026-06-21T07:00:00Z .. "
                     "2026-06-21T15:00:00Z");
  EXPECT_NO_THROW(load_world(planning::load_mission_scenario(
      write_scenario(dir.path(), "fits", with_atlas, crs_at(t, 0, 0, 30), crs_at(t, 10, 0, 30),
                     "astar", "2026-06-21T14:30:00Z", 1800))));
  // 'crs' positions on a single bundle: refused by make_request, naming the field.
  planning::MissionScenario sc;
  sc.file = "s.json";
  sc.start.crs = Eigen::Vector3d(1, 2, 3);
  sc.goal.local = Eigen::Vector3d(1, 2, 3);
  planning::ScenarioWorld w;
  w.origin = t.origin;
  EXPECT_THROW(
      {
        try {
          (void)planning::make_request(sc, w);
        } catch (const RangeError& e) {
          EXPECT_NE(std::string(e.what()).find("mission.start: 'crs' positions need a tiled city"),
                    std::string::npos)
              << e.what();
          throw;
        }
      },
      RangeError);
  // Through the program: non-zero exit, the error named, nothing written.
  const fs::path bad =
      write_scenario(dir.path(), "cli_outside", city, crs_at(t, 0, 1e5, 30), crs_at(t, 10, 0, 30));
  const auto run =
      helio::test::run_cli("plan " + bad.string() + " --out " + (dir.path() / "out").string());
  EXPECT_NE(run.exit_code, 0);
  EXPECT_NE(run.err.find("is in no tile of the city"), std::string::npos) << run.output;
  EXPECT_FALSE(fs::exists(dir.path() / "out" / "summary.json"));
}

}  // namespace
}  // namespace helio::app
