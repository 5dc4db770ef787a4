// Shadows across tile borders: the five real Berlin LoD2 files imported as a city of 250 m tiles,
// each tile's atlas (its per-slot halo moved into its frame) against the exact point test
// (ExactShadow, CGAL's exact predicates) on the same area imported as ONE bundle in the tile's
// frame, at every cell centre, at low sun (5 to 10 degrees, shadows up to ~900 m long) and high.
#include "helio/mapping/city.hpp"
#include "helio/mapping/georeference.hpp"
#include "helio/mapping/importers.hpp"
#include "helio/mapping/units.hpp"
#include "helio/shadow/city_atlas.hpp"
#include "helio/shadow/exact_shadow.hpp"
#include "helio/shadow/sun.hpp"
#include "support/files.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <vector>

namespace helio::shadow {
namespace {

namespace fs = std::filesystem;
using Eigen::Vector3d;

const fs::path kBerlin = fs::path(HELIO_ASSETS_DIR) / "cities" / "berlin";
constexpr double kTileM = 250.0;
constexpr double kVoxelM = 4.0;  // occupancy is not under test: coarse keeps the import short
constexpr double kCellM = 2.0;   // atlas cells
constexpr double kLowSunMinDeg = 5.0;
constexpr double kLowSunMaxDeg = 10.0;
constexpr double kBorderBandM = 20.0;
constexpr std::size_t kBorderPoints = 3000;
// North of the 83 m and 81 m towers' tiles (391250_5819000, 391500_5819000): the morning sun
// (north-east) throws their shadows south-west, the evening sun (north-west) south-east.
const std::string kMorningTile = "391000_5818750";
const std::string kEveningTile = "391500_5818750";

/// June slots: two low morning suns, two low evening suns and the noon sun (times chosen so
/// that sun_position puts the low ones between 5 and 10 degrees; the test checks it).
const std::vector<UtcTime> kMorning = {parse_iso8601("2024-06-21T03:40Z"),
                                       parse_iso8601("2024-06-21T04:00Z")};
const std::vector<UtcTime> kEvening = {parse_iso8601("2024-06-21T18:20Z"),
                                       parse_iso8601("2024-06-21T18:40Z")};
const UtcTime kNoon = parse_iso8601("2024-06-21T11:00Z");

double elevation_deg(const Vector3d& sun) { return rad_to_deg(std::asin(sun.z())); }

class BerlinTiles : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = std::make_unique<test::TempDir>("helio_tile_atlas_");
    mapping::CityImportRequest r;
    r.sources = {kBerlin};
    r.tile_size_m = kTileM;
    r.voxelize.resolution_m = kVoxelM;
    city_ = mapping::import_tiled_city(r, dir_->path() / "city").manifest;
  }
  static void TearDownTestSuite() {
    singles_.clear();
    dir_.reset();
  }

  static fs::path city_dir() { return dir_->path() / "city"; }
  static const mapping::CityTile& tile(const std::string& id) {
    for (const auto& t : city_.tiles)
      if (t.id == id) return t;
    throw std::runtime_error("no tile " + id);
  }
  /// The independent truth: all five files imported as one bundle in the tile's frame.
  static const mapping::CityBundle& single(const std::string& id) {
    auto& slot = singles_[id];
    if (!slot) {
      mapping::ImportRequest request;
      request.sources = mapping::expand_sources({kBerlin});
      request.voxelize.resolution_m = kVoxelM;
      request.frame_origin = tile(id).origin;
      slot = std::make_unique<mapping::CityBundle>(mapping::import_city(request));
    }
    return *slot;
  }

  static std::unique_ptr<test::TempDir> dir_;
  static mapping::CityManifest city_;
  static std::map<std::string, std::unique_ptr<mapping::CityBundle>> singles_;
};
std::unique_ptr<test::TempDir> BerlinTiles::dir_;
mapping::CityManifest BerlinTiles::city_;
std::map<std::string, std::unique_ptr<mapping::CityBundle>> BerlinTiles::singles_;

/// Cells of `shadow` whose state differs from the exact test at their centre.
std::size_t mismatches(const AtlasGrid& g, const SlotShadow& shadow, const ExactShadow& exact,
                       const Vector3d& sun, std::size_t& compared) {
  std::vector<Vector3d> centres;
  centres.reserve(g.columns() * g.nz);
  for (std::uint32_t iy = 0; iy < g.ny; ++iy)
    for (std::uint32_t ix = 0; ix < g.nx; ++ix)
      for (std::uint32_t k = 0; k < g.nz; ++k) centres.push_back(g.cell_centre(ix, iy, k));
  const std::vector<std::uint8_t> truth = exact.shaded_batch(centres, sun);
  std::size_t bad = 0, i = 0;
  for (std::size_t c = 0; c < g.columns(); ++c)
    for (std::uint32_t k = 0; k < g.nz; ++k, ++i) bad += shadow.shaded(c, k) != (truth[i] != 0);
  compared += centres.size();
  return bad;
}

TEST_F(BerlinTiles, TileAtlasEqualsTheExactTestOnOneBundleAtEveryCellCentre) {
  for (const auto& [id, low] : {std::pair{kMorningTile, kMorning}, {kEveningTile, kEvening}}) {
    std::vector<UtcTime> times = low;
    times.push_back(kNoon);
    std::sort(times.begin(), times.end());
    TileAtlasOptions options;
    options.resolution_m = kCellM;
    const AtlasData atlas = build_tile_atlas(city_dir(), city_, id, times, options);
    const mapping::CityBundle own = mapping::load_bundle(city_dir() / tile(id).file);
    EXPECT_EQ(atlas.bundle_id, own.metadata.bundle_id);
    ASSERT_EQ(atlas.slots.size(), times.size());
    const ExactShadow exact(single(id).mesh);
    const ShadowRasterizer own_only(own.mesh, atlas.grid);  // the halo switched off
    std::size_t compared = 0, without_halo = 0, unused = 0;
    for (std::size_t s = 0; s < times.size(); ++s) {
      const Vector3d& sun = atlas.slots[s].sun_enu;
      const SunPosition truth_sun =
          sun_position(atlas.origin.lat_deg, atlas.origin.lon_deg, atlas.origin.h_m, times[s]);
      EXPECT_LT((sun - truth_sun.direction_enu).norm(), 1e-12);
      if (std::find(low.begin(), low.end(), times[s]) != low.end()) {
        EXPECT_GE(elevation_deg(sun), kLowSunMinDeg);
        EXPECT_LE(elevation_deg(sun), kLowSunMaxDeg);
      }
      const std::size_t bad = mismatches(atlas.grid, atlas.shadows[s], exact, sun, compared);
      const std::size_t off = mismatches(atlas.grid, own_only.compute(sun), exact, sun, unused);
      EXPECT_EQ(bad, 0u) << id << " slot " << s;
      without_halo += off;
      std::cout << id << " slot " << format_iso8601(times[s]) << " elevation " << elevation_deg(sun)
                << " deg: " << bad << " mismatches with the halo, " << off << " without\n";
    }
    EXPECT_GT(compared, 1000000u) << id;
    EXPECT_GT(without_halo, 0u) << id << ": the test cannot tell the halo from no halo";
    std::cout << id << ": " << compared << " cell centres compared, grid " << atlas.grid.nx << " x "
              << atlas.grid.ny << " x " << atlas.grid.nz << "\n";
  }
}

}  // namespace
}  // namespace helio::shadow
