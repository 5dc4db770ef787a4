// `helio sunhours CITY` as a user runs it, on two neighbouring real Berlin LoD2 files imported as
// a city of 500 m tiles: the hours at sampled CRS cells against a brute-force count over the day's
// slots of the exact point test (ExactShadow, CGAL's exact predicates) on the same two files
// imported as ONE bundle in the owning tile's frame; and bad input refused.
#include "helio/mapping/bundle.hpp"
#include "helio/mapping/city.hpp"
#include "helio/mapping/georeference.hpp"
#include "helio/mapping/importers.hpp"
#include "helio/shadow/exact_shadow.hpp"
#include "helio/shadow/sun.hpp"
#include "helio/shadow/time.hpp"
#include "support/cli.hpp"
#include "support/files.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

namespace helio::shadow {
namespace {

namespace fs = std::filesystem;
using Eigen::Vector3d;
using helio::test::CliRun;
using helio::test::run_cli;

const fs::path kBerlin = fs::path(HELIO_ASSETS_DIR) / "cities" / "berlin";
const std::vector<fs::path> kFiles = {kBerlin / "tile_3900_5819.gml",
                                      kBerlin / "tile_3910_5819.gml"};
constexpr double kTileM = 500.0;
constexpr double kVoxelM = 8.0;    // occupancy is not under test: coarse keeps the import short
constexpr double kMapCellM = 5.0;  // the CRS raster and the tiles' cells
constexpr double kHeightM = 1.5;
constexpr double kStepS = 3600.0;  // --step 1h
constexpr std::size_t kSamplesPerTile = 60;
constexpr std::size_t kTilesChecked = 3;

struct Row {
  double easting = 0, northing = 0, hours = 0;
  std::string tile;
  double x = 0, y = 0;
};

std::vector<Row> read_csv(const fs::path& file) {
  std::ifstream in(file);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "easting_m,northing_m,hours,tile,tile_x_m,tile_y_m");
  std::vector<Row> rows;
  while (std::getline(in, line)) {
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream s(line);
    Row r;
    s >> r.easting >> r.northing >> r.hours >> r.tile >> r.x >> r.y;
    rows.push_back(r);
  }
  return rows;
}

class CitySunhours : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = std::make_unique<test::TempDir>("helio_city_sunhours_");
    mapping::CityImportRequest r;
    r.sources = kFiles;
    r.tile_size_m = kTileM;
    r.voxelize.resolution_m = kVoxelM;
    city_ = mapping::import_tiled_city(r, city_dir()).manifest;
  }
  static void TearDownTestSuite() { dir_.reset(); }
  static fs::path city_dir() { return dir_->path() / "city"; }
  static const mapping::CityTile& tile(const std::string& id) {
    for (const auto& t : city_.tiles)
      if (t.id == id) return t;
    throw std::runtime_error("no tile " + id);
  }

  static std::unique_ptr<test::TempDir> dir_;
  static mapping::CityManifest city_;
};
std::unique_ptr<test::TempDir> CitySunhours::dir_;
mapping::CityManifest CitySunhours::city_;

/// The sun at the middle of every step of the local mean solar day at the tile's origin
/// (00:00 local mean time = 00:00Z - lon/15 h) while it is above the horizon there.
std::vector<Vector3d> daylight_suns(const mapping::GeoPoint& origin, const std::string& date) {
  const double day0 = parse_iso8601(date + "T00:00:00Z").unix_s - origin.lon_deg / 15.0 * 3600.0;
  std::vector<Vector3d> suns;
  for (double t = day0 + kStepS / 2; t < day0 + 86400; t += kStepS) {
    const SunPosition sun = sun_position(origin.lat_deg, origin.lon_deg, origin.h_m, UtcTime{t});
    if (sun.direction_enu.z() > 0) suns.push_back(sun.direction_enu);
  }
  return suns;
}

/// Brute force: step/3600 for every daylight slot in which the point is not shaded.
double exact_hours(const ExactShadow& exact, const std::vector<Vector3d>& suns, const Vector3d& p) {
  double hours = 0;
  for (const Vector3d& sun : suns) hours += exact.shaded(p, sun) ? 0.0 : kStepS / 3600;
  return hours;
}

TEST_F(CitySunhours, HoursAtCrsCellsEqualTheExactTestOnOneBundleInTheOwningTilesFrame) {
  const fs::path png = dir_->path() / "sun.png", csv = dir_->path() / "sun.csv";
  const CliRun run = run_cli("sunhours " + city_dir().string() +
                             " --date 2024-06-21 --height 1.5 --step 1h --resolution 5 --out " +
                             png.string() + " --csv " + csv.string());
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_NE(run.output.find("tile " + std::to_string(city_.tiles.size()) + "/"),
            std::string::npos)
      << run.output;  // progress per tile
  EXPECT_GT(fs::file_size(png), 0u);
  const std::vector<Row> rows = read_csv(csv);

  // Every tile's cells: owned by the tile, and the tile-frame point the CSV names is the CRS
  // cell centre moved into the tile's frame, up to half a cell on each axis (the centre of the
  // tile cell holding it).
  std::map<std::string, std::vector<const Row*>> by_tile;
  std::map<std::string, std::unique_ptr<mapping::Georeference>> frames;
  for (const Row& r : rows) {
    const auto& t = tile(r.tile);
    EXPECT_TRUE(r.easting >= t.bounds.min().x() && r.easting < t.bounds.max().x() &&
                r.northing >= t.bounds.min().y() && r.northing < t.bounds.max().y());
    auto& frame = frames[r.tile];  // PROJ's set-up is slow: one per tile
    if (!frame) frame = std::make_unique<mapping::Georeference>(city_.crs, t.origin);
    const Vector3d p = frame->to_local({r.easting, r.northing, t.origin.h_m});
    EXPECT_LE(std::abs(p.x() - r.x), kMapCellM / 2 + 1e-6) << r.easting << ", " << r.northing;
    EXPECT_LE(std::abs(p.y() - r.y), kMapCellM / 2 + 1e-6) << r.easting << ", " << r.northing;
    by_tile[r.tile].push_back(&r);
  }
  double area_cells = 0;
  for (const auto& t : city_.tiles) area_cells += t.bounds.volume() / (kMapCellM * kMapCellM);
  EXPECT_EQ(rows.size(), static_cast<std::size_t>(std::llround(area_cells)));

  // The busiest tiles (most buildings), sampled evenly, against the exact test.
  std::vector<mapping::CityTile> tiles = city_.tiles;
  std::sort(tiles.begin(), tiles.end(),
            [](const auto& a, const auto& b) { return a.buildings > b.buildings; });
  tiles.resize(std::min(tiles.size(), kTilesChecked));
  std::size_t checked = 0, partly_shaded = 0;
  for (const auto& t : tiles) {
    mapping::ImportRequest request;
    request.sources = kFiles;
    request.voxelize.resolution_m = kVoxelM;
    request.frame_origin = t.origin;
    const mapping::CityBundle single = mapping::import_city(request);
    const ExactShadow exact(single.mesh);
    const auto meta = mapping::load_bundle_metadata(city_dir() / t.file);
    const double ground = std::min(0.0, meta.bbox.min().z());  // docs/city.md: z = 0 is ground
    const std::vector<Vector3d> suns = daylight_suns(t.origin, "2024-06-21");
    const double day_hours = suns.size() * kStepS / 3600;
    const auto& cells = by_tile[t.id];
    ASSERT_FALSE(cells.empty()) << t.id;
    const std::size_t stride = std::max<std::size_t>(1, cells.size() / kSamplesPerTile);
    for (std::size_t i = 0; i < cells.size(); i += stride) {
      const Row& r = *cells[i];
      const double truth = exact_hours(exact, suns, {r.x, r.y, ground + kHeightM});
      EXPECT_NEAR(r.hours, truth, 1e-3) << t.id << " at " << r.easting << ", " << r.northing;
      ++checked;
      if (truth > 0 && truth < day_hours) ++partly_shaded;
    }
  }
  EXPECT_GE(checked, kSamplesPerTile);
  EXPECT_GT(partly_shaded, 0u) << "no sample in a shadow: the test cannot tell";
  std::cout << checked << " CRS cells checked against ExactShadow, " << partly_shaded
            << " of them shaded for part of the day\n";
}

TEST_F(CitySunhours, BadInputIsRefused) {
  const std::string base = "sunhours " + city_dir().string() + " --out " +
                           (dir_->path() / "bad.png").string() + " --resolution 25";
  const CliRun below = run_cli(base + " --date 2024-06-21 --height -1");
  EXPECT_NE(below.exit_code, 0);
  EXPECT_NE(below.output.find("--height"), std::string::npos) << below.output;
  const CliRun date = run_cli(base + " --date 2024-6-21 --height 1.5");
  EXPECT_NE(date.exit_code, 0);
  EXPECT_NE(date.output.find("YYYY-MM-DD"), std::string::npos) << date.output;
  EXPECT_FALSE(fs::exists(dir_->path() / "bad.png"));
}

}  // namespace
}  // namespace helio::shadow
