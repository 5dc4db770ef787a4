// app::open_world and app::load_world, the one world-opening policy (world.hpp,
// docs/world.md), on a real bundle (a box imported by mapping::import_city and written to disk)
// and real atlas files: the sun window spans the atlas's slots (or the mission), the clearance
// map is cut to the altitude band plus the cap, atlases of other bundles are refused, and a
// city imported in memory has air up to the band's top.
#include "helio/app/world.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/shadow/atlas.hpp"
#include "support/files.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

namespace helio::app {
namespace {

namespace fs = std::filesystem;

/// 2026-06-21T00:00Z: 20454 days to 2026-01-01 plus 171 days, times 86400 s.
constexpr double kMidsummer2026 = (20454.0 + 171) * 86400;
constexpr double kHour = 3600;

const shadow::LocalEnvironment& local(const planning::ScenarioWorld& w) {
  const auto* env = dynamic_cast<const shadow::LocalEnvironment*>(w.env.get());
  if (!env) throw std::runtime_error("not a LocalEnvironment");
  return *env;
}

/// A 20 m (x) by 10 m (y) by 15 m box on the ground at (0..20, 0..10), imported at 1 m, and two
/// atlases: one of this bundle with slots at 10:00, 10:15 and 10:30 UTC, one of another bundle.
class World : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = helio::test::make_temp_dir("helio_test_world_");
    helio::test::write_box_obj(dir_ / "box.obj");
    mapping::ImportRequest ir;
    ir.sources.push_back(dir_ / "box.obj");
    ir.options.crs_override = "LOCAL";
    ir.options.origin = mapping::GeoPoint{52.5, 13.4, 30};
    ir.voxelize.resolution_m = 1;
    const mapping::CityBundle b = mapping::import_city(ir);
    mapping::write_bundle(b, bundle());
    const Eigen::Vector3d sun = Eigen::Vector3d(0.3, -0.5, 0.8).normalized();
    const std::vector<shadow::AtlasSlot> slots = {{shadow::UtcTime{first_slot()}, sun},
                                                  {shadow::UtcTime{first_slot() + 900}, sun},
                                                  {shadow::UtcTime{last_slot()}, sun}};
    const auto data = shadow::build_atlas(b.mesh, b.metadata.bundle_id, b.metadata.origin,
                                          b.metadata.bbox, slots, {}, 900);
    shadow::write_atlas(data, atlas());
    auto other = data;
    other.bundle_id = "another-bundle";
    shadow::write_atlas(other, other_atlas());
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }

  static fs::path bundle() { return dir_ / "bundle"; }
  static fs::path atlas() { return dir_ / "box.atlas"; }
  static fs::path other_atlas() { return dir_ / "other.atlas"; }
  static double first_slot() { return kMidsummer2026 + 10 * kHour; }
  static double last_slot() { return kMidsummer2026 + 10.5 * kHour; }

  /// A city scenario over the bundle; `extra_city` and `departure` are spliced in.
  static planning::MissionScenario scenario(const std::string& extra_city,
                                            const std::string& departure, double z_min,
                                            double z_max) {
    const std::string text =
        R"({"city": {"bundle": ")" + bundle().string() + "\"" + extra_city +
        R"(}, "vehicle": {"z_min_m": )" + std::to_string(z_min) + R"(, "z_max_m": )" +
        std::to_string(z_max) + R"(}, "mission": {"start": [-15, 5, )" + std::to_string(z_min) +
        R"(], "goal": [35, 5, )" + std::to_string(z_min) + "]" + departure + "}}";
    return planning::parse_mission_scenario(nlohmann::json::parse(text), "inline", dir_);
  }

  static fs::path dir_;
};
fs::path World::dir_;

TEST_F(World, SunWindowSpansTheAtlasSlotsWithAnHourEitherSide) {
  WorldSource s;
  s.bundle = bundle();
  s.atlas = atlas();
  const app::World w = open_world(s);
  const auto& o = w.env->options();
  ASSERT_TRUE(o.sun_window_start.has_value());
  EXPECT_DOUBLE_EQ(o.sun_window_start->unix_s, first_slot() - kHour);
  EXPECT_DOUBLE_EQ(o.sun_window_s, (last_slot() - first_slot()) + 2 * kHour);
  EXPECT_TRUE(w.env->has_atlas());
  EXPECT_EQ(w.info.atlas, "box.atlas");
  // info's slot summary (a viewer's time slider) is the three slots this fixture wrote.
  EXPECT_EQ(w.info.atlas_slots.count, 3u);
  EXPECT_EQ(w.info.atlas_slots.first.unix_s, first_slot());
  EXPECT_EQ(w.info.atlas_slots.last.unix_s, last_slot());
  EXPECT_EQ(w.info.atlas_slots.step_s, 900.0);
  EXPECT_EQ(w.info.bundle_id, w.bundle->metadata.bundle_id);
  EXPECT_DOUBLE_EQ(w.info.origin_lat_deg, 52.5);
  // A scenario over the same bundle and atlas gets the same window, whatever its departure
  // (here half a year later): one policy for the server and the scenarios.
  const auto sc = scenario(R"(, "atlas": ")" + atlas().string() + "\"",
                           R"(, "departure": "2026-12-21T12:00Z")", 30, 40);
  const auto sw = load_world(sc);  // keeps the environment alive
  const auto& so = local(sw).options();
  ASSERT_TRUE(so.sun_window_start.has_value());
  EXPECT_DOUBLE_EQ(so.sun_window_start->unix_s, first_slot() - kHour);
  EXPECT_DOUBLE_EQ(so.sun_window_s, (last_slot() - first_slot()) + 2 * kHour);
}

TEST_F(World, WithoutAtlasTheWindowSpansTheMissionOrNothing) {
  // 2026-06-21T16:00+02:00 = 14:00Z: window 13:00Z .. 21:00Z (6 h of mission, 1 h margins).
  const auto sc = scenario("", R"(, "departure": "2026-06-21T16:00+02:00")", 30, 40);
  const auto w = load_world(sc);
  const auto& o = local(w).options();
  ASSERT_TRUE(o.sun_window_start.has_value());
  EXPECT_DOUBLE_EQ(o.sun_window_start->unix_s, kMidsummer2026 + 13 * kHour);
  EXPECT_DOUBLE_EQ(o.sun_window_s, 8 * kHour);
  // A fixed sun needs no ephemeris; a server without atlas and mission has no window.
  WorldUse fixed;
  fixed.departure = shadow::UtcTime{kMidsummer2026};
  fixed.fixed_sun_enu = Eigen::Vector3d(0, 0, 1);
  WorldSource s;
  s.bundle = bundle();
  EXPECT_FALSE(open_world(s, fixed).env->options().sun_window_start.has_value());
  EXPECT_FALSE(open_world(s).env->options().sun_window_start.has_value());
}

TEST_F(World, ClearanceIsCutToTheBandPlusTheCap) {
  // 10 m west of the box, 5 m above the flat ground (z = 0): the true clearance is 5 m (the
  // ground; the box's west wall x = 0 is 10 m away). 5 m west of the wall at 12 m: 5 m (the
  // wall; the ground is 12 m below).
  const Eigen::Vector3d low(-10, 5, 5), near_wall(-5, 5, 12);
  WorldSource s;
  s.bundle = bundle();
  const app::World whole = open_world(s);  // the server: no band, the whole map
  EXPECT_FALSE(whole.env->options().clearance_box.has_value());
  EXPECT_NEAR(whole.env->clearance(low), 5.0, 1.0);  // within one 1 m voxel
  // Band 30..40 m with the default 20 m cap: clearance map over z in [10, 60] only.
  const auto sc = scenario("", R"(, "departure": "2026-06-21T16:00+02:00")", 30, 40);
  const auto band_world = load_world(sc);
  const auto& env = local(band_world);
  ASSERT_TRUE(env.options().clearance_box.has_value());
  const auto bounds = env.bounds();
  const auto& cb = *env.options().clearance_box;
  EXPECT_DOUBLE_EQ(env.options().max_clearance_m, 20.0);
  EXPECT_DOUBLE_EQ(cb.min().z(), std::max(bounds.min().z(), 30.0 - 20.0));
  EXPECT_DOUBLE_EQ(cb.max().z(), std::min(bounds.max().z(), 40.0 + 20.0));
  EXPECT_EQ(cb.min().head<2>(), bounds.min().head<2>());
  EXPECT_EQ(cb.max().head<2>(), bounds.max().head<2>());
  EXPECT_EQ(env.clearance(low), 0.0);  // outside the box: unknown counts as no clearance
  EXPECT_NEAR(env.clearance(near_wall), 5.0, 1.0);
  // The server's --clearance-max is the same cap.
  WorldUse capped;
  capped.max_clearance_m = 3;
  EXPECT_NEAR(open_world(s, capped).env->clearance(low), 3.0, 1e-6);
}

TEST_F(World, AtlasOfAnotherBundleIsRefused) {
  WorldSource s;
  s.bundle = bundle();
  s.atlas = other_atlas();
  try {
    (void)open_world(s);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("another-bundle"), std::string::npos) << m;
    const auto id = mapping::load_bundle_metadata(bundle()).bundle_id;
    EXPECT_NE(m.find(id), std::string::npos) << m;
  }
  const auto sc = scenario(R"(, "atlas": ")" + other_atlas().string() + "\"",
                           R"(, "departure": "2026-06-21T16:00+02:00")", 30, 40);
  EXPECT_THROW(load_world(sc), InputError);
}

TEST_F(World, MissingBundleAndMissingImportNameTheField) {
  const std::string text = R"({"city": {"bundle": "nowhere", "import": "missing.gml"},
    "mission": {"start": [0, 0, 40], "goal": [10, 0, 40], "departure_unix_s": 0}})";
  const auto sc = planning::parse_mission_scenario(nlohmann::json::parse(text), "scene.json", dir_);
  try {
    (void)load_world(sc);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("scene.json: field 'city.import'"), std::string::npos)
        << e.what();
  }
  const auto no_import = planning::parse_mission_scenario(
      nlohmann::json::parse(
          R"({"city": "nowhere", "mission": {"start": [0, 0, 40], "goal": [10, 0, 40],
          "departure_unix_s": 0}})"),
      "scene.json", dir_);
  try {
    (void)load_world(no_import);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("scene.json: field 'city.bundle'"), std::string::npos)
        << e.what();
  }
}

TEST(WorldImport, CityImportedInMemoryHasAirUpToTheBandTop) {
  // The Delft CityGML sample: its roofs are far below 150 m, so the default 50 m of air above
  // the highest roof would end the map below the band's top.
  const std::string text = R"({"city": {"import": ")" HELIO_ASSETS_DIR
                           R"(/cities/small/delft-citygml2.xml", "resolution": 2},
    "vehicle": {"z_min_m": 20, "z_max_m": 150},
    "mission": {"start": [0, 0, 20], "goal": [10, 0, 20], "departure_unix_s": 0}})";
  const auto sc = planning::parse_mission_scenario(nlohmann::json::parse(text), "inline", ".");
  const auto w = load_world(sc);
  EXPECT_NE(w.note.find("imported in memory"), std::string::npos) << w.note;
  EXPECT_GE(w.env->bounds().max().z(), 150.0);
  ASSERT_TRUE(w.bundle);
  EXPECT_LT(w.bundle->metadata.bbox.max().z() + 50.0, 150.0);
}

}  // namespace
}  // namespace helio::app
