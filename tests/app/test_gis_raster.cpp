// GeoTIFF outputs (docs/gis.md) as a user makes them: `helio sunhours ... --geotiff` and
// `helio shadow-map` on the real Berlin-Kreuzberg tile (one bundle) and on two real Berlin
// files as a city of 500 m tiles, read back with GDAL's C API. The truth is independent of the
// code under test: the geotransform is recomputed here from the bundle's metadata (or the
// city's tile squares) with PROJ called directly, the CRS is compared with GDAL's own EPSG
// definition (OSRIsSame), every cell is compared with the CSV the same command writes (for a
// bundle: the local cell that holds the cell centre, found through PROJ here), and shadow-map
// cells are compared with what `helio query ... sunlit` answers at their centres.
#include "helio/mapping/bundle.hpp"
#include "support/cli.hpp"
#include "support/files.hpp"

#include <gdal.h>
#include <ogr_srs_api.h>
#include <proj.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
using helio::test::CliRun;
using helio::test::run_cli;

const fs::path kBerlin = fs::path(HELIO_ASSETS_DIR) / "cities" / "berlin";
constexpr double kCellM = 4.0;    // raster cells: coarse keeps the test short
constexpr double kHeightM = 1.5;  // above the ground
const std::string kDay = "2026-06-21";
const std::string kTime = "2026-06-21T16:00:00+02:00";

std::string q(const fs::path& p) {
  std::string s = "'";
  s += p.string();
  s += '\'';
  return s;
}

/// PROJ, called here: a bundle's local ENU frame (topocentric about its origin) to and from
/// a projected CRS through WGS 84.
class TestFrame {
 public:
  TestFrame(const std::string& crs, const helio::mapping::GeoPoint& o) {
    ctx_ = proj_context_create();
    std::ostringstream def;
    def.precision(17);
    def << "+proj=pipeline +step +inv +proj=topocentric +ellps=WGS84 +lat_0=" << o.lat_deg
        << " +lon_0=" << o.lon_deg << " +h_0=" << o.h_m
        << " +step +inv +proj=cart +ellps=WGS84 +step +proj=unitconvert +xy_in=rad +xy_out=deg";
    local_to_geo_ = proj_create(ctx_, def.str().c_str());
    PJ* raw = proj_create_crs_to_crs(ctx_, "EPSG:4326", crs.c_str(), nullptr);
    geo_to_crs_ = proj_normalize_for_visualization(ctx_, raw);  // lon, lat -> easting, northing
    proj_destroy(raw);
  }
  ~TestFrame() {
    proj_destroy(local_to_geo_);
    proj_destroy(geo_to_crs_);
    proj_context_destroy(ctx_);
  }
  Eigen::Vector3d to_crs(const Eigen::Vector3d& local) const {
    const PJ_COORD g =
        proj_trans(local_to_geo_, PJ_FWD, proj_coord(local.x(), local.y(), local.z(), 0));
    const PJ_COORD c = proj_trans(geo_to_crs_, PJ_FWD, proj_coord(g.v[0], g.v[1], 0, 0));
    return {c.v[0], c.v[1], g.v[2]};
  }
  Eigen::Vector3d to_local(const Eigen::Vector3d& crs) const {
    const PJ_COORD g = proj_trans(geo_to_crs_, PJ_INV, proj_coord(crs.x(), crs.y(), 0, 0));
    const PJ_COORD l = proj_trans(local_to_geo_, PJ_INV, proj_coord(g.v[0], g.v[1], crs.z(), 0));
    return {l.v[0], l.v[1], l.v[2]};
  }

 private:
  PJ_CONTEXT* ctx_ = nullptr;
  PJ* local_to_geo_ = nullptr;
  PJ* geo_to_crs_ = nullptr;
};

/// A GeoTIFF read back through GDAL.
struct Tif {
  std::array<double, 6> gt{};
  int cols = 0, rows = 0;
  GDALDataType type = GDT_Unknown;
  double nodata = 0;
  bool has_nodata = false;
  std::vector<double> values;  ///< row-major, row 0 north
  bool same_crs = false;       ///< OSRIsSame with GDAL's EPSG definition
  std::string authority_code;

  double at(double e, double n) const {
    const auto col = static_cast<int>(std::floor((e - gt[0]) / gt[1]));
    const auto row = static_cast<int>(std::floor((n - gt[3]) / gt[5]));
    EXPECT_TRUE(col >= 0 && row >= 0 && col < cols && row < rows) << e << " " << n;
    return values[std::size_t(row) * std::size_t(cols) + std::size_t(col)];
  }
  Eigen::Vector2d centre(int col, int row) const {
    return {gt[0] + (col + 0.5) * gt[1], gt[3] + (row + 0.5) * gt[5]};
  }
};

Tif read_tif(const fs::path& file, int epsg) {
  GDALAllRegister();
  Tif t;
  GDALDatasetH ds = GDALOpen(file.c_str(), GA_ReadOnly);
  EXPECT_NE(ds, nullptr) << file;
  if (!ds) return t;
  EXPECT_EQ(GDALGetRasterCount(ds), 1);
  GDALGetGeoTransform(ds, t.gt.data());
  t.cols = GDALGetRasterXSize(ds);
  t.rows = GDALGetRasterYSize(ds);
  OGRSpatialReferenceH got = OSRNewSpatialReference(GDALGetProjectionRef(ds));
  OGRSpatialReferenceH want = OSRNewSpatialReference(nullptr);
  OSRImportFromEPSG(want, epsg);
  t.same_crs = got && OSRIsSame(got, want);
  const char* code = got ? OSRGetAuthorityCode(got, nullptr) : nullptr;
  t.authority_code = code ? code : "";
  OSRDestroySpatialReference(got);
  OSRDestroySpatialReference(want);
  GDALRasterBandH band = GDALGetRasterBand(ds, 1);
  t.type = GDALGetRasterDataType(band);
  int ok = 0;
  t.nodata = GDALGetRasterNoDataValue(band, &ok);
  t.has_nodata = ok != 0;
  t.values.resize(std::size_t(t.cols) * std::size_t(t.rows));
  EXPECT_EQ(GDALRasterIO(band, GF_Read, 0, 0, t.cols, t.rows, t.values.data(), t.cols, t.rows,
                         GDT_Float64, 0, 0),
            CE_None);
  GDALClose(ds);
  return t;
}

std::vector<std::vector<double>> read_numeric_csv(const fs::path& file, std::string* header) {
  std::ifstream in(file);
  std::string line;
  std::getline(in, line);
  if (header) *header = line;
  std::vector<std::vector<double>> rows;
  while (std::getline(in, line)) {
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream s(line);
    std::vector<double> r;
    std::string word;
    while (s >> word) r.push_back(std::strtod(word.c_str(), nullptr));
    rows.push_back(r);
  }
  return rows;
}

/// The expected north-up CRS grid over a bundle's local grid (the sun-hours layer: the bbox
/// rounded outwards to whole cells from its south-west corner): the envelope of its corners
/// converted with PROJ, rounded outwards to multiples of the cell.
std::array<double, 6> expected_bundle_gt(const helio::mapping::BundleMetadata& m,
                                         const TestFrame& f, int* cols, int* rows) {
  const auto& b = m.bbox;
  const double nx = std::max(1.0, std::ceil((b.max().x() - b.min().x()) / kCellM - 1e-9));
  const double ny = std::max(1.0, std::ceil((b.max().y() - b.min().y()) / kCellM - 1e-9));
  const double z = b.min().z() + kHeightM;
  double e0 = INFINITY, e1 = -INFINITY, n0 = INFINITY, n1 = -INFINITY;
  for (double x : {b.min().x(), b.min().x() + nx * kCellM})
    for (double y : {b.min().y(), b.min().y() + ny * kCellM}) {
      const auto c = f.to_crs({x, y, z});
      e0 = std::min(e0, c.x()), e1 = std::max(e1, c.x());
      n0 = std::min(n0, c.y()), n1 = std::max(n1, c.y());
    }
  const double x0 = std::floor(e0 / kCellM) * kCellM, y1 = std::ceil(n1 / kCellM) * kCellM;
  *cols = int(std::ceil((e1 - x0) / kCellM - 1e-9));
  *rows = int(std::ceil((y1 - n0) / kCellM - 1e-9));
  return {x0, kCellM, 0, y1, 0, -kCellM};
}

void expect_gt(const Tif& t, const std::array<double, 6>& want, int cols, int rows) {
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(t.gt[std::size_t(i)], want[std::size_t(i)], 1e-6) << i;
  EXPECT_EQ(t.cols, cols);
  EXPECT_EQ(t.rows, rows);
}

class GisRaster : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = std::make_unique<helio::test::TempDir>("helio_gis_raster_");
  }
  static void import_bundle() {
    const CliRun b = run_cli("import " + q(kBerlin / "kreuzberg_3910_5817.gml") +
                             " --resolution 4 --out " + q(bundle()));
    ASSERT_EQ(b.exit_code, 0) << b.output;
  }
  static void TearDownTestSuite() { dir_.reset(); }
  static fs::path bundle() { return dir_->path() / "berlin"; }
  static fs::path path(const std::string& name) { return dir_->path() / name; }
  static void import_city() {
    const CliRun c = run_cli("import " + q(kBerlin / "tile_3900_5819.gml") + " " +
                             q(kBerlin / "tile_3910_5819.gml") +
                             " --tile-size 500 --resolution 8 --out " + q(path("city")));
    ASSERT_EQ(c.exit_code, 0) << c.output;
  }
  static std::unique_ptr<helio::test::TempDir> dir_;
};
std::unique_ptr<helio::test::TempDir> GisRaster::dir_;

// The bundle's local frame is turned against the CRS grid by the meridian convergence (about
// -1.3 degrees here): the GeoTIFF is on the CRS grid, each cell holding the CSV's value of the
// local cell its centre falls in.
TEST_F(GisRaster, BundleSunHoursGeoTiffIsOnTheCrsGridWithTheCsvValues) {
  import_bundle();
  const CliRun r = run_cli("sunhours " + q(bundle()) + " --date " + kDay +
                           " --height 1.5 --step 1h --resolution 4 --out " + q(path("s.png")) +
                           " --csv " + q(path("s.csv")) + " --geotiff " + q(path("s.tif")));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto meta = helio::mapping::load_bundle_metadata(bundle());
  ASSERT_EQ(meta.crs, "EPSG:25833");
  const TestFrame frame(meta.crs, meta.origin);
  {  // docs/gis.md: the convergence at the tile's origin is about -1.27 degrees (PROJ here)
    PJ_CONTEXT* ctx = proj_context_create();
    PJ* crs = proj_create(ctx, meta.crs.c_str());
    const double deg = 3.14159265358979323846 / 180;
    const PJ_FACTORS f =
        proj_factors(crs, proj_coord(meta.origin.lon_deg * deg, meta.origin.lat_deg * deg, 0, 0));
    EXPECT_NEAR(f.meridian_convergence / deg, -1.27, 0.01);
    proj_destroy(crs);
    proj_context_destroy(ctx);
  }
  const Tif t = read_tif(path("s.tif"), 25833);
  int cols = 0, rows = 0;
  const auto want = expected_bundle_gt(meta, frame, &cols, &rows);
  expect_gt(t, want, cols, rows);
  EXPECT_TRUE(t.same_crs);
  EXPECT_EQ(t.authority_code, "25833");
  EXPECT_EQ(t.type, GDT_Float32);
  ASSERT_TRUE(t.has_nodata);
  EXPECT_EQ(t.nodata, -9999.0);

  std::string header;
  const auto csv = read_numeric_csv(path("s.csv"), &header);
  ASSERT_EQ(header, "x_m,y_m,hours");
  const double x0 = meta.bbox.min().x(), y0 = meta.bbox.min().y();
  std::map<std::pair<long, long>, double> local;
  for (const auto& row : csv)
    local[{std::lround((row[0] - x0) / kCellM - 0.5), std::lround((row[1] - y0) / kCellM - 0.5)}] =
        row[2];
  std::size_t with_data = 0, nodata = 0, turned = 0;
  const double z = meta.bbox.min().z() + kHeightM;
  const Eigen::Vector2d origin_crs = frame.to_crs({0, 0, z}).head<2>();
  for (int row = 0; row < t.rows; ++row)
    for (int col = 0; col < t.cols; ++col) {
      const Eigen::Vector2d c = t.centre(col, row);
      const Eigen::Vector3d p = frame.to_local({c.x(), c.y(), meta.origin.h_m + z});
      const double v = t.values[std::size_t(row) * std::size_t(t.cols) + std::size_t(col)];
      const auto it = local.find(
          {long(std::floor((p.x() - x0) / kCellM)), long(std::floor((p.y() - y0) / kCellM))});
      if (it == local.end()) {
        EXPECT_EQ(v, -9999.0) << col << "," << row;
        ++nodata;
        continue;
      }
      ++with_data;
      EXPECT_NEAR(v, it->second, 1e-4) << "cell " << col << "," << row;
      // A naive raster (local x, y taken as easting, northing offsets from the origin's)
      // would put this value more than a cell away from where it belongs.
      if ((p.head<2>() - (c - origin_crs)).norm() > kCellM) ++turned;
    }
  EXPECT_EQ(with_data + nodata, std::size_t(t.cols) * std::size_t(t.rows));
  EXPECT_GT(with_data, csv.size() * 9 / 10);  // the CRS grid covers the local one
  EXPECT_GT(nodata, 0u);                      // and its turned corners stick out
  EXPECT_GT(turned, 0u);  // the convergence moves cells by more than one cell somewhere
}

// A city's raster is its CRS grid already: the union of the tile squares, every cell the CSV's.
TEST_F(GisRaster, CitySunHoursGeoTiffIsTheUnionOfTheTileSquaresWithTheCsvValues) {
  import_city();
  const CliRun r = run_cli("sunhours " + q(path("city")) + " --date " + kDay +
                           " --height 1.5 --step 3h --resolution 10 --out " + q(path("c.png")) +
                           " --csv " + q(path("c.csv")) + " --geotiff " + q(path("c.tif")));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto city = nlohmann::json::parse(helio::test::read_file(path("city") / "city.json"));
  double e0 = INFINITY, e1 = -INFINITY, n0 = INFINITY, n1 = -INFINITY;
  for (const auto& tile : city["tiles"]) {
    e0 = std::min(e0, tile["bounds"]["min"][0].get<double>());
    n0 = std::min(n0, tile["bounds"]["min"][1].get<double>());
    e1 = std::max(e1, tile["bounds"]["max"][0].get<double>());
    n1 = std::max(n1, tile["bounds"]["max"][1].get<double>());
  }
  const Tif t = read_tif(path("c.tif"), 25833);
  expect_gt(t, {e0, 10, 0, n1, 0, -10}, int((e1 - e0) / 10), int((n1 - n0) / 10));
  EXPECT_EQ(city["crs"], "EPSG:25833");
  EXPECT_TRUE(t.same_crs);
  EXPECT_EQ(t.type, GDT_Float32);
  std::ifstream in(path("c.csv"));
  std::string line;
  std::getline(in, line);
  ASSERT_EQ(line.rfind("easting_m,northing_m,hours,", 0), 0u) << line;
  std::vector<bool> seen(t.values.size(), false);
  std::size_t rows = 0;
  while (std::getline(in, line)) {
    double e = 0, n = 0, h = 0;
    ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf", &e, &n, &h), 3) << line;
    EXPECT_NEAR(t.at(e, n), h, 1e-4) << line;
    const auto col = std::size_t((e - t.gt[0]) / 10), row = std::size_t((t.gt[3] - n) / 10);
    seen[row * std::size_t(t.cols) + col] = true;
    ++rows;
  }
  EXPECT_GT(rows, 1000u);
  for (std::size_t i = 0; i < seen.size(); ++i)
    if (!seen[i]) {
      EXPECT_EQ(t.values[i], -9999.0) << i;  // every other cell: nodata
    }
}

/// `helio query WORLD sunlit ...` at the points, one request; its answers.
std::vector<bool> query_sunlit(const fs::path& world, const std::string& atlas,
                               const std::vector<Eigen::Vector3d>& points) {
  std::ostringstream args;
  args.precision(10);
  args << "query " << q(world) << (atlas.empty() ? "" : " --atlas " + atlas) << " sunlit";
  for (const auto& p : points) args << " " << p.x() << " " << p.y() << " " << p.z();
  args << " --time " << kTime << " --json";
  const CliRun r = run_cli(args.str());
  EXPECT_EQ(r.exit_code, 0) << r.output;
  std::vector<bool> out;
  const nlohmann::json reply = nlohmann::json::parse(r.out);
  for (const auto& v : reply.at("sunlit")) out.push_back(v.get<bool>());
  return out;
}

/// Checks a shadow map against its CSV (every cell) and picks up to n cells of each answer.
std::vector<std::vector<double>> check_map_against_csv(const Tif& t, const fs::path& csv_file,
                                                       std::size_t n) {
  EXPECT_EQ(t.type, GDT_Byte);
  EXPECT_TRUE(t.has_nodata);
  EXPECT_EQ(t.nodata, 255.0);
  std::string header;
  const auto csv = read_numeric_csv(csv_file, &header);
  EXPECT_EQ(header, "easting_m,northing_m,height_m,x_m,y_m,z_m,sunlit");
  std::vector<bool> seen(t.values.size(), false);
  std::vector<std::vector<double>> picked;
  std::size_t lit = 0, shade = 0;
  for (const auto& row : csv) {
    EXPECT_EQ(t.at(row[0], row[1]), row[6]);
    const auto col = std::size_t((row[0] - t.gt[0]) / t.gt[1]);
    const auto r = std::size_t((t.gt[3] - row[1]) / t.gt[1]);
    seen[r * std::size_t(t.cols) + col] = true;
    std::size_t& count = row[6] == 1 ? lit : shade;
    // spread the spot checks over the map: every 97th cell of each kind
    if (count++ % 97 == 0 && picked.size() < 2 * n) picked.push_back(row);
  }
  std::size_t nodata = 0;
  for (std::size_t i = 0; i < seen.size(); ++i)
    if (!seen[i]) {
      EXPECT_EQ(t.values[i], 255.0) << i;
      ++nodata;
    }
  EXPECT_GT(lit, 100u);
  EXPECT_GT(shade, 100u);
  EXPECT_GT(nodata, 100u);  // inside buildings
  return picked;
}

// 16:00 CEST: sunlit 1, shade 0, nodata inside buildings; equal to `helio query` at the cell
// centres, with and without the atlas, and a time outside the atlas refused.
TEST_F(GisRaster, BundleShadowMapIsWhatQueryAnswersAtTheCellCentres) {
  import_bundle();
  const CliRun a = run_cli("atlas " + q(bundle()) +
                           " --start 2026-06-21T15:00+02:00 --end 2026-06-21T17:00+02:00 --step "
                           "15m --resolution 4 --out " +
                           q(path("b.atlas")));
  ASSERT_EQ(a.exit_code, 0) << a.output;
  const auto meta = helio::mapping::load_bundle_metadata(bundle());
  const TestFrame frame(meta.crs, meta.origin);
  for (const std::string& atlas : {std::string(), q(path("b.atlas"))}) {
    SCOPED_TRACE(atlas.empty() ? "exact" : "atlas");
    const CliRun r = run_cli("shadow-map " + q(bundle()) + " --time " + kTime +
                             " --height 1.5 --resolution 4 --out " + q(path("m.tif")) + " --csv " +
                             q(path("m.csv")) + (atlas.empty() ? "" : " --atlas " + atlas));
    ASSERT_EQ(r.exit_code, 0) << r.output;
    const Tif t = read_tif(path("m.tif"), 25833);
    int cols = 0, rows = 0;
    const auto want = expected_bundle_gt(meta, frame, &cols, &rows);
    expect_gt(t, want, cols, rows);
    EXPECT_TRUE(t.same_crs);
    const auto picked = check_map_against_csv(t, path("m.csv"), 10);
    std::vector<Eigen::Vector3d> points;
    for (const auto& row : picked) {
      // The point asked is the cell centre in the local frame (PROJ here), on the layer.
      const Eigen::Vector3d p = frame.to_local({row[0], row[1], row[2]});
      EXPECT_NEAR(p.x(), row[3], 1e-3);
      EXPECT_NEAR(p.y(), row[4], 1e-3);
      EXPECT_NEAR(row[5], meta.bbox.min().z() + kHeightM, 1e-6);
      points.emplace_back(row[3], row[4], row[5]);
    }
    const auto lit = query_sunlit(bundle(), atlas, points);
    ASSERT_EQ(lit.size(), picked.size());
    for (std::size_t i = 0; i < picked.size(); ++i)
      EXPECT_EQ(lit[i], picked[i][6] == 1) << picked[i][0] << " " << picked[i][1];
  }
  const CliRun late =
      run_cli("shadow-map " + q(bundle()) + " --time 2026-06-21T20:00+02:00 --height 1.5 --atlas " +
              q(path("b.atlas")) + " --out " + q(path("late.tif")));
  EXPECT_NE(late.exit_code, 0);
  EXPECT_NE(late.output.find("outside the atlas"), std::string::npos) << late.output;
  EXPECT_FALSE(fs::exists(path("late.tif")));
}

TEST_F(GisRaster, CityShadowMapIsWhatQueryAnswersAtTheCellCentres) {
  import_city();
  const CliRun r = run_cli("shadow-map " + q(path("city")) + " --time " + kTime +
                           " --height 1.5 --resolution 10 --out " + q(path("cm.tif")) + " --csv " +
                           q(path("cm.csv")));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Tif t = read_tif(path("cm.tif"), 25833);
  EXPECT_TRUE(t.same_crs);
  const auto picked = check_map_against_csv(t, path("cm.csv"), 10);
  std::vector<Eigen::Vector3d> points;
  for (const auto& row : picked) points.emplace_back(row[0], row[1], row[2]);  // CRS
  const auto lit = query_sunlit(path("city"), "", points);
  ASSERT_EQ(lit.size(), picked.size());
  for (std::size_t i = 0; i < picked.size(); ++i)
    EXPECT_EQ(lit[i], picked[i][6] == 1) << picked[i][0] << " " << picked[i][1];
}

/// Names of the files in `dir` (to see that a failed run left nothing behind).
std::vector<std::string> listing(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

TEST_F(GisRaster, BadInputIsRefusedNamingTheProblemAndWritesNothing) {
  const fs::path out = path("bad");
  fs::create_directories(out);
  helio::test::write_box_obj(out / "box.obj");
  ASSERT_EQ(run_cli("import " + q(out / "box.obj") + " --origin 52.5,13.4 --resolution 2 --out " +
                    q(path("box")))
                .exit_code,
            0);
  const auto before = listing(out);
  struct Case {
    std::string args, says;
  };
  const std::vector<Case> cases = {
      {"sunhours " + q(path("box")) + " --date " + kDay + " --height 2 --out " + q(out / "x.png") +
           " --geotiff " + q(out / "x.tif"),
       "no CRS"},
      {"shadow-map " + q(path("box")) + " --time " + kTime + " --height 2 --out " +
           q(out / "x.tif"),
       "no CRS"},
      {"shadow-map " + q(path("box")) + " --time " + kTime + " --height -1 --out " +
           q(out / "x.tif"),
       "--height"},
      {"shadow-map " + q(path("box")) + " --time " + kTime + " --height 1 --out " +
           q(out / "missing" / "x.tif"),
       "does not exist"},
      {"shadow-map " + q(path("box")) + " --time " + kTime + " --height 1 --out " +
           q(out / "x.png"),
       ".tif"},
      {"sunhours " + q(path("box")) + " --date " + kDay + " --height 1 --out " + q(out / "x.png") +
           " --geotiff " + q(out / "missing" / "x.tif"),
       "does not exist"},
  };
  for (const auto& c : cases) {
    const CliRun r = run_cli(c.args);
    EXPECT_NE(r.exit_code, 0) << c.args;
    EXPECT_NE(r.output.find(c.says), std::string::npos) << c.args << "\n" << r.output;
    EXPECT_EQ(listing(out), before) << c.args;  // no partial or temporary file
  }
}

}  // namespace
