// A city's atlas in work units on one process (app/city_atlas_run.hpp): the plan covers every
// tile's daylight slots once, each unit's file is what build_tile_atlas gives and verifies, the
// manifest's records match the files, a resumed run rebuilds exactly the missing, corrupt and
// wrong units, and an atlas directory of another city is refused. Nothing here depends on how
// far a tile's halo reaches. The same run on two MPI ranks: tests/app/mpi_city_atlas.sh.
#include "helio/app/city_atlas_run.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/mapping/files.hpp"
#include "helio/shadow/sun.hpp"
#include "support/files.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>

namespace helio::app {
namespace {

namespace fs = std::filesystem;

constexpr double kTileM = 500;
constexpr double kVoxelM = 4;  // coarse: the atlas reads the mesh, not the voxels
constexpr double kCellM = 2;
constexpr double kStepS = 3600;
constexpr std::size_t kSlotsPerUnit = 3;
constexpr double kPi = 3.14159265358979323846;

/// 2024-06-21T04:00Z and 18:00Z (19,895 days after 1970-01-01, then the hours).
constexpr double kMidsummer2024 = 19895.0 * 86400;
const shadow::UtcTime kStart{kMidsummer2024 + 4 * 3600};
const shadow::UtcTime kEnd{kMidsummer2024 + 18 * 3600};

/// Device and inode: equal before and after when a file was not written again.
std::pair<dev_t, ino_t> inode(const fs::path& file) {
  struct stat st {};
  if (::stat(file.c_str(), &st) != 0) throw std::runtime_error("stat " + file.string());
  return {st.st_dev, st.st_ino};
}

class CityAtlasRun : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = helio::test::make_temp_dir("helio_test_city_atlas_");
    mapping::CityImportRequest r;
    const fs::path berlin = fs::path(HELIO_ASSETS_DIR) / "cities" / "berlin";
    r.sources = {berlin / "tile_3900_5819.gml", berlin / "tile_3910_5819.gml"};
    r.tile_size_m = kTileM;
    r.voxelize.resolution_m = kVoxelM;
    city_ = mapping::import_tiled_city(r, dir_ / "city").manifest;
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }

  static CityAtlasRequest request(const fs::path& out) {
    CityAtlasRequest q;
    q.city_dir = dir_ / "city";
    q.out_dir = out;
    q.start = kStart;
    q.end = kEnd;
    q.step_s = kStepS;
    q.slots_per_unit = kSlotsPerUnit;
    q.tile.resolution_m = kCellM;
    return q;
  }

  static fs::path dir_;
  static mapping::CityManifest city_;
};
fs::path CityAtlasRun::dir_;
mapping::CityManifest CityAtlasRun::city_;

TEST_F(CityAtlasRun, PlanCoversEveryTilesDaylightSlotsOnceLargestCostFirst) {
  const CityAtlasPlan plan = plan_city_atlas(request(dir_ / "plan_only"));
  // Daylight, independently: the tile whose centre is nearest the centre of all the squares.
  Eigen::AlignedBox2d all;
  for (const auto& t : city_.tiles) all.extend(t.bounds);
  const mapping::CityTile* centre = &city_.tiles.front();
  for (const auto& t : city_.tiles) {
    if ((t.bounds.center() - all.center()).norm() < (centre->bounds.center() - all.center()).norm())
      centre = &t;
  }
  std::vector<shadow::UtcTime> daylight;
  for (double t = kStart.unix_s; t <= kEnd.unix_s; t += kStepS) {
    const auto sun = shadow::sun_position(centre->origin.lat_deg, centre->origin.lon_deg,
                                          centre->origin.h_m, shadow::UtcTime{t});
    if (sun.apparent_zenith_rad < kPi / 2) daylight.push_back({t});  // apparent sun up
  }
  ASSERT_GE(daylight.size(), 10u);
  EXPECT_EQ(plan.manifest.slot_times, daylight);

  std::map<std::string, std::vector<int>> covered;  // tile -> times each slot is in a unit
  for (const auto& t : city_.tiles) covered[t.id].assign(daylight.size(), 0);
  for (const auto& u : plan.manifest.units) {
    EXPECT_LE(u.slot_count, kSlotsPerUnit);
    EXPECT_EQ(u.file, "tiles/" + u.tile_id + "/" + std::to_string(u.first_slot) + "_" +
                          std::to_string(u.slot_count) + ".atlas");
    for (std::size_t k = u.first_slot; k < u.first_slot + u.slot_count; ++k)
      ++covered.at(u.tile_id).at(k);
  }
  for (const auto& [tile, counts] : covered) {
    for (std::size_t k = 0; k < counts.size(); ++k)
      EXPECT_EQ(counts[k], 1) << tile << " slot " << k;
  }
  std::vector<std::size_t> sorted = plan.order;
  std::sort(sorted.begin(), sorted.end());
  for (std::size_t i = 0; i < sorted.size(); ++i) ASSERT_EQ(sorted[i], i);
  for (std::size_t i = 1; i < plan.order.size(); ++i)
    EXPECT_GE(plan.unit_cost[plan.order[i - 1]], plan.unit_cost[plan.order[i]]);
}

TEST_F(CityAtlasRun, EveryUnitFileVerifiesAndIsWhatTheTileBuildGives) {
  const fs::path out = dir_ / "run";
  const CityAtlasRunResult r = run_city_atlas_local(request(out));
  EXPECT_EQ(r.computed, r.manifest.units.size());
  EXPECT_EQ(r.skipped, 0u);
  const shadow::CityAtlasManifest on_disk = shadow::load_city_atlas_manifest(out);
  EXPECT_EQ(shadow::city_atlas_manifest_to_json(on_disk),
            shadow::city_atlas_manifest_to_json(r.manifest));
  EXPECT_EQ(on_disk.city_digest, sha256_file(dir_ / "city" / "city.json"));
  std::map<std::string, std::string> bundle_id;
  for (const auto& t : city_.tiles)
    bundle_id[t.id] = mapping::load_bundle_metadata(dir_ / "city" / t.file).bundle_id;
  for (const auto& u : on_disk.units) {
    const fs::path file = out / u.file;
    EXPECT_EQ(u.sha256, sha256_file(file)) << u.file;
    EXPECT_EQ(u.bytes, fs::file_size(file)) << u.file;
    EXPECT_GT(u.cpu_s, 0) << u.file;
    const shadow::Atlas atlas = shadow::Atlas::open(file, bundle_id.at(u.tile_id));
    ASSERT_EQ(atlas.slot_count(), u.slot_count);
    for (std::size_t k = 0; k < u.slot_count; ++k)
      EXPECT_EQ(atlas.slot(k).time, on_disk.slot_times[u.first_slot + k]);
  }
  // Byte for byte the atlas of that tile and those slots built on its own.
  const auto& u = on_disk.units.at(on_disk.units.size() / 2);
  const auto first = on_disk.slot_times.begin() + static_cast<std::ptrdiff_t>(u.first_slot);
  const std::vector<shadow::UtcTime> times(first,
                                           first + static_cast<std::ptrdiff_t>(u.slot_count));
  shadow::TileAtlasOptions options;
  options.resolution_m = kCellM;
  const fs::path alone = dir_ / "alone.atlas";
  shadow::write_atlas(shadow::build_tile_atlas(dir_ / "city", city_, u.tile_id, times, options),
                      alone);
  EXPECT_EQ(helio::test::read_file(alone), helio::test::read_file(out / u.file));
}

TEST_F(CityAtlasRun, ResumedRunRebuildsOnlyMissingCorruptAndWrongUnitsToTheSameBytes) {
  const fs::path out = dir_ / "resume";
  const CityAtlasRunResult first = run_city_atlas_local(request(out));
  const auto& units = first.manifest.units;
  ASSERT_GE(units.size(), 6u);
  std::map<std::string, std::string> bytes;
  std::map<std::string, std::pair<dev_t, ino_t>> before;
  for (const auto& u : units) {
    bytes[u.file] = helio::test::read_file(out / u.file);
    before[u.file] = inode(out / u.file);
  }
  // Three bad units: one deleted, one with a byte flipped in its middle, and one replaced by a
  // valid file of the same tile and slot count but other slots (units 0 and 1 are tile 0's
  // slots 0..2 and 3..5).
  const std::string deleted = units[2].file, corrupt = units[4].file, wrong = units[1].file;
  ASSERT_EQ(units[0].tile_id, units[1].tile_id);
  ASSERT_EQ(units[0].slot_count, units[1].slot_count);
  fs::remove(out / deleted);
  {
    std::fstream f(out / corrupt, std::ios::in | std::ios::out | std::ios::binary);
    f.seekg(static_cast<std::streamoff>(bytes[corrupt].size() / 2));
    const char c = static_cast<char>(f.get());
    f.seekp(static_cast<std::streamoff>(bytes[corrupt].size() / 2));
    f.put(static_cast<char>(c ^ 0x5a));
  }
  fs::copy_file(out / units[0].file, out / wrong, fs::copy_options::overwrite_existing);
  fs::remove(out / shadow::kCityAtlasManifestFile);  // as after a run killed before the end
  // and the temporary sibling a write killed half-way leaves
  const fs::path stale =
      (out / deleted).parent_path() / ("." + fs::path(deleted).filename().string() + ".tmp-1-0-x");
  std::ofstream(stale) << "half a unit";

  const CityAtlasRunResult again = run_city_atlas_local(request(out));
  EXPECT_EQ(again.computed, 3u);
  EXPECT_EQ(again.skipped, units.size() - 3);
  EXPECT_FALSE(fs::exists(stale));
  for (const auto& u : units) {
    EXPECT_EQ(helio::test::read_file(out / u.file), bytes[u.file]) << u.file;
    const bool rebuilt = u.file == deleted || u.file == corrupt || u.file == wrong;
    if (!rebuilt) {
      EXPECT_EQ(inode(out / u.file), before[u.file]) << u.file << " written again";
    }
  }
  auto json = shadow::city_atlas_manifest_to_json(again.manifest);
  auto json0 = shadow::city_atlas_manifest_to_json(first.manifest);
  for (auto* j : {&json, &json0}) {
    for (auto& u : (*j)["units"]) u.erase("cpu_s");
  }
  EXPECT_EQ(json, json0);

  const CityAtlasRunResult third = run_city_atlas_local(request(out));
  EXPECT_EQ(third.computed, 0u);
  EXPECT_EQ(third.skipped, units.size());
  // With atlas.json there, a kept unit keeps the cost recorded when it was built.
  for (std::size_t i = 0; i < units.size(); ++i)
    EXPECT_EQ(third.manifest.units[i].cpu_s, again.manifest.units[i].cpu_s) << units[i].file;
}

TEST_F(CityAtlasRun, AnotherCitysAtlasDirectoryBadOptionsAndNightAreRefused) {
  const fs::path out = dir_ / "other";
  fs::create_directories(out);
  shadow::CityAtlasManifest other;
  other.city_digest = std::string(64, 'a');
  other.crs = city_.crs;
  shadow::write_city_atlas_manifest(other, out);
  try {
    run_city_atlas_local(request(out));
    FAIL() << "an atlas directory of another city was accepted";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("an atlas of another city"), std::string::npos) << what;
    EXPECT_NE(what.find(std::string(64, 'a')), std::string::npos) << what;
  }
  auto q = request(dir_ / "bad");
  q.slots_per_unit = 0;
  EXPECT_THROW(plan_city_atlas(q), RangeError);
  q = request(dir_ / "bad");
  q.start = shadow::UtcTime{kMidsummer2024 - 2 * 3600};  // 22:00Z to 00:00Z: night in Berlin
  q.end = shadow::UtcTime{kMidsummer2024};
  EXPECT_THROW(plan_city_atlas(q), RangeError);
  q = request(dir_ / "city" / "city.json");  // --out names a file
  EXPECT_THROW(plan_city_atlas(q), InputError);
}

TEST(CityAtlasLaunch, MpiOnlyWhenMpirunOrSrunStartedTheProcess) {
  // This suite runs without mpirun: run_city_atlas must not initialise MPI here.
  ASSERT_EQ(std::getenv("OMPI_COMM_WORLD_SIZE"), nullptr);
  ASSERT_EQ(std::getenv("PMIX_RANK"), nullptr);
  ASSERT_EQ(std::getenv("PMI_RANK"), nullptr);
  EXPECT_FALSE(launched_by_mpi());
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK"}) {
    ::setenv(name, "0", 1);
    EXPECT_TRUE(launched_by_mpi()) << name;
    ::unsetenv(name);
    EXPECT_FALSE(launched_by_mpi()) << name;
  }
}

}  // namespace
}  // namespace helio::app
