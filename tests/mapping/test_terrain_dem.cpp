// `--terrain DEM`: GeoTIFFs written here with GDAL (a sloped plane in EPSG:25832 with a known
// height function), OSM buildings standing on it, the ground following it, and the refusals.
#include "helio/mapping/bundle.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/mapping/georeference.hpp"
#include "support/files.hpp"

#include <gdal_priv.h>
#include <gtest/gtest.h>
#include <ogr_spatialref.h>
#include <proj.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace helio::mapping {
namespace {

/// Two 10 m high buildings of about 36 m x 22 m near (50 N, 10 E), 70 m apart.
constexpr const char* kOsm = R"(<?xml version="1.0" encoding="UTF-8"?>
<osm version="0.6">
  <node id="1" lat="50.0000" lon="10.0000"/><node id="2" lat="50.0000" lon="10.0005"/>
  <node id="3" lat="50.0002" lon="10.0005"/><node id="4" lat="50.0002" lon="10.0000"/>
  <node id="5" lat="50.0000" lon="10.0015"/><node id="6" lat="50.0000" lon="10.0020"/>
  <node id="7" lat="50.0002" lon="10.0020"/><node id="8" lat="50.0002" lon="10.0015"/>
  <way id="10"><nd ref="1"/><nd ref="2"/><nd ref="3"/><nd ref="4"/><nd ref="1"/>
    <tag k="building" v="yes"/><tag k="height" v="10"/></way>
  <way id="11"><nd ref="5"/><nd ref="6"/><nd ref="7"/><nd ref="8"/><nd ref="5"/>
    <tag k="building" v="yes"/><tag k="height" v="10"/></way>
</osm>
)";

constexpr double kPixelM = 5.0;
constexpr double kMarginM = 200.0;  ///< DEM beyond the buildings on every side.

/// Geographic (lon, lat degrees) <-> EPSG:25832 (easting, northing), straight from PROJ.
class Utm32 {
 public:
  Utm32() {
    ctx_ = proj_context_create();
    PJ* raw = proj_create_crs_to_crs(ctx_, "EPSG:4326", "EPSG:25832", nullptr);
    pj_ = proj_normalize_for_visualization(ctx_, raw);
    proj_destroy(raw);
  }
  ~Utm32() {
    proj_destroy(pj_);
    proj_context_destroy(ctx_);
  }
  Eigen::Vector2d en(double lon, double lat) const {
    const PJ_COORD c = proj_trans(pj_, PJ_FWD, proj_coord(lon, lat, 0, 0));
    return {c.xy.x, c.xy.y};
  }

 private:
  PJ_CONTEXT* ctx_ = nullptr;
  PJ* pj_ = nullptr;
};

/// The plane the DEMs sample: 2 % up to the east, 1 % up to the north, 40 m at (e0, n0).
struct Plane {
  double e0 = 0, n0 = 0;
  double operator()(const Eigen::Vector2d& en) const {
    return 40.0 + 0.02 * (en.x() - e0) + 0.01 * (en.y() - n0);
  }
};

struct DemSpec {
  Eigen::Vector2d west_north;  ///< Upper-left corner, EPSG:25832.
  int nx = 0, ny = 0;
  bool with_crs = true;
  bool nodata_in_middle = false;
  int epsg = 25832;  ///< EPSG:4326: west_north and pixel in degrees (lon, lat).
  double pixel = kPixelM;
  const Utm32* geographic = nullptr;  ///< For EPSG:4326: evaluates the plane at UTM positions.
};

void write_geotiff(const std::filesystem::path& file, const DemSpec& s, const Plane& plane) {
  GDALAllRegister();
  GDALDriver* driver = GetGDALDriverManager()->GetDriverByName("GTiff");
  ASSERT_NE(driver, nullptr);
  GDALDataset* ds = driver->Create(file.c_str(), s.nx, s.ny, 1, GDT_Float32, nullptr);
  ASSERT_NE(ds, nullptr);
  double gt[6] = {s.west_north.x(), s.pixel, 0, s.west_north.y(), 0, -s.pixel};
  ds->SetGeoTransform(gt);
  if (s.with_crs) {
    OGRSpatialReference srs;
    srs.importFromEPSG(s.epsg);
    ds->SetSpatialRef(&srs);
  }
  std::vector<float> z(static_cast<std::size_t>(s.nx) * s.ny);
  for (int j = 0; j < s.ny; ++j)
    for (int i = 0; i < s.nx; ++i) {
      const Eigen::Vector2d xy(gt[0] + (i + 0.5) * s.pixel, gt[3] - (j + 0.5) * s.pixel);
      const Eigen::Vector2d en = s.geographic ? s.geographic->en(xy.x(), xy.y()) : xy;
      z[static_cast<std::size_t>(j) * s.nx + i] = static_cast<float>(plane(en));
    }
  constexpr float kNodata = -9999.0f;
  ds->GetRasterBand(1)->SetNoDataValue(kNodata);
  if (s.nodata_in_middle) z[static_cast<std::size_t>(s.ny / 2) * s.nx + s.nx / 2] = kNodata;
  ASSERT_EQ(ds->GetRasterBand(1)->RasterIO(GF_Write, 0, 0, s.nx, s.ny, z.data(), s.nx, s.ny,
                                           GDT_Float32, 0, 0),
            CE_None);
  GDALClose(ds);
}

class TerrainDem : public ::testing::Test {
 protected:
  void SetUp() override {
    osm_ = dir_.write("two.osm", kOsm);
    const Eigen::Vector2d sw = utm_.en(10.0000, 50.0000), ne = utm_.en(10.0020, 50.0002);
    const Eigen::Vector2d nw = utm_.en(10.0000, 50.0002), se = utm_.en(10.0020, 50.0000);
    lo_ = sw.cwiseMin(nw).cwiseMin(ne).cwiseMin(se).array() - kMarginM;
    hi_ = sw.cwiseMax(nw).cwiseMax(ne).cwiseMax(se).array() + kMarginM;
    plane_ = {lo_.x(), lo_.y()};
  }
  /// A DEM over [lo_, hi_] (or only its western part up to `east`).
  DemSpec spec(double east = std::numeric_limits<double>::quiet_NaN()) const {
    DemSpec s;
    s.west_north = {lo_.x(), hi_.y()};
    s.nx = static_cast<int>(std::ceil(((std::isnan(east) ? hi_.x() : east) - lo_.x()) / kPixelM));
    s.ny = static_cast<int>(std::ceil((hi_.y() - lo_.y()) / kPixelM));
    return s;
  }
  CityBundle import_with(const std::filesystem::path& dem) const {
    ImportRequest req;
    req.sources = {osm_};
    req.terrain = dem;
    req.voxelize.resolution_m = 1.0;
    return import_city(req);
  }
  /// The plane's height under a local point, as a local z (independent: PROJ and the plane).
  double plane_local_z(const Georeference& frame, const Eigen::Vector3d& local) const {
    GeoPoint g = frame.local_to_geographic(local);
    g.h_m = plane_(utm_.en(g.lon_deg, g.lat_deg));
    return frame.geographic_to_local(g).z();
  }

  test::TempDir dir_{"helio_terrain_"};
  std::filesystem::path osm_;
  Utm32 utm_;
  Eigen::Vector2d lo_, hi_;
  Plane plane_;
};

TEST_F(TerrainDem, OsmBuildingsStandOnTheLowestTerrainUnderTheirFootprint) {
  const auto dem = dir_.path() / "plane.tif";
  write_geotiff(dem, spec(), plane_);
  const CityBundle b = import_with(dem);
  ASSERT_EQ(b.buildings.size(), 2u);
  const Georeference frame("EPSG:4326", b.metadata.origin);
  for (const auto& building : b.buildings) {
    double base = std::numeric_limits<double>::infinity(), top = -base;
    for (const auto& v : building.vertices) {
      base = std::min(base, v.z());
      top = std::max(top, v.z());
    }
    // The plane is lowest at one of the footprint's corners (a linear function on a polygon).
    double expected = std::numeric_limits<double>::infinity();
    for (const auto& v : building.vertices) expected = std::min(expected, plane_local_z(frame, v));
    EXPECT_NEAR(base, expected, 0.02) << building.id;
    EXPECT_NEAR(top - base, 10.0, 0.02) << building.id;
  }
}

TEST_F(TerrainDem, AGeographicDemLikeGlo30WorksToo) {
  // EPSG:4326 (lon, lat) samples like Copernicus GLO-30, 0.0001 degrees apart, the same plane.
  constexpr double kDeg = 0.0001;
  DemSpec s;
  s.epsg = 4326;
  s.pixel = kDeg;
  s.geographic = &utm_;
  s.west_north = {9.997, 50.0022};
  s.nx = 80;  // to 10.005 E
  s.ny = 44;  // to 49.9978 N
  const auto dem = dir_.path() / "geographic.tif";
  write_geotiff(dem, s, plane_);
  const CityBundle b = import_with(dem);
  const Georeference frame("EPSG:4326", b.metadata.origin);
  for (const auto& building : b.buildings) {
    double base = std::numeric_limits<double>::infinity();
    double expected = base;
    for (const auto& v : building.vertices) {
      base = std::min(base, v.z());
      expected = std::min(expected, plane_local_z(frame, v));
    }
    EXPECT_NEAR(base, expected, 0.02) << building.id;
  }
}

TEST_F(TerrainDem, GroundCellsFollowThePlane) {
  const auto dem = dir_.path() / "plane.tif";
  write_geotiff(dem, spec(), plane_);
  const CityBundle b = import_with(dem);
  const Georeference frame("EPSG:4326", b.metadata.origin);
  Eigen::AlignedBox2d footprint;
  for (const auto& building : b.buildings)
    for (const auto& v : building.vertices) footprint.extend(v.head<2>());
  int checked = 0;
  // Between and beside the buildings (not under them): 4 m steps over the footprint + 10 m.
  constexpr double kStepM = 4.0, kBesideM = 10.0;
  for (double x = footprint.min().x() - kBesideM; x <= footprint.max().x() + kBesideM; x += kStepM)
    for (double y = footprint.min().y() - kBesideM; y <= footprint.max().y() + kBesideM;
         y += kStepM) {
      bool under = false;
      for (const auto& building : b.buildings) {
        Eigen::AlignedBox2d box;
        for (const auto& v : building.vertices) box.extend(v.head<2>());
        under = under || box.exteriorDistance(Eigen::Vector2d(x, y)) < 2.0;
      }
      if (under) continue;
      const double ground = plane_local_z(frame, {x, y, 0});
      // One cell (1 m) either side of the true ground: occupied below, free above.
      EXPECT_EQ(b.occupancy->state({x, y, ground - 1.0}), CellState::kOccupied) << x << ' ' << y;
      EXPECT_EQ(b.occupancy->state({x, y, ground + 1.0}), CellState::kFree) << x << ' ' << y;
      ++checked;
    }
  EXPECT_GT(checked, 100);
}

TEST_F(TerrainDem, ADemWithoutCrsIsRefusedNamingTheFile) {
  const auto dem = dir_.path() / "no_crs.tif";
  DemSpec s = spec();
  s.with_crs = false;
  write_geotiff(dem, s, plane_);
  try {
    import_with(dem);
    FAIL() << "a DEM without CRS was accepted";
  } catch (const CrsError& e) {
    EXPECT_NE(std::string(e.what()).find(dem.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("no CRS"), std::string::npos) << e.what();
  }
}

TEST_F(TerrainDem, ADemNotCoveringTheCityIsRefusedNamingTheFile) {
  const auto dem = dir_.path() / "west.tif";
  // Up to the middle between the two buildings: the eastern one is not covered.
  write_geotiff(dem, spec(utm_.en(10.0010, 50.0001).x()), plane_);
  try {
    import_with(dem);
    FAIL() << "a DEM not covering the city was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(dem.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("does not cover the city"), std::string::npos) << e.what();
  }
}

TEST_F(TerrainDem, NodataInsideTheCityIsRefused) {
  const auto dem = dir_.path() / "hole.tif";
  DemSpec s = spec();
  s.nodata_in_middle = true;  // the DEM's centre lies between the two buildings
  write_geotiff(dem, s, plane_);
  EXPECT_THROW(import_with(dem), InputError);
}

TEST(TerrainDemCityGml, CityGmlBuildingsKeepTheirOwnGroundSurfaces) {
  // two_lods.gml: a 10 m x 10 m building in EPSG:25832 at (500000, 5400000), its base 100 m
  // high; the DEM around it lies about 46 m high, so standing on it would move the building.
  const auto gml = std::filesystem::path(HELIO_TEST_DATA_DIR) / "citygml" / "two_lods.gml";
  test::TempDir dir("helio_terrain_gml_");
  const auto dem = dir.path() / "plane.tif";
  const Plane plane{499800.0, 5399800.0};
  DemSpec s;
  s.west_north = {499800.0, 5400210.0};
  s.nx = s.ny = 82;  // 410 m at 5 m
  write_geotiff(dem, s, plane);
  ImportRequest req;
  req.sources = {gml};
  req.voxelize.resolution_m = 1.0;
  const CityBundle without = import_city(req);
  req.terrain = dem;
  const CityBundle with = import_city(req);
  ASSERT_EQ(with.buildings.size(), without.buildings.size());
  for (std::size_t i = 0; i < with.buildings.size(); ++i) {
    ASSERT_EQ(with.buildings[i].vertices.size(), without.buildings[i].vertices.size());
    for (std::size_t k = 0; k < with.buildings[i].vertices.size(); ++k)
      EXPECT_EQ(with.buildings[i].vertices[k], without.buildings[i].vertices[k]);
  }
  // The ground beside the building follows the DEM (about 54 m below the base), not the base.
  const Georeference frame("EPSG:4326", with.metadata.origin);
  const Eigen::Vector3d beside(-15.0, 0.0, 0.0);
  GeoPoint g = frame.local_to_geographic(beside);
  g.h_m = plane(Utm32().en(g.lon_deg, g.lat_deg));
  const double ground = frame.geographic_to_local(g).z();
  EXPECT_EQ(with.occupancy->state({beside.x(), beside.y(), ground - 1.0}), CellState::kOccupied);
  EXPECT_EQ(with.occupancy->state({beside.x(), beside.y(), ground + 1.0}), CellState::kFree);
}

}  // namespace
}  // namespace helio::mapping
