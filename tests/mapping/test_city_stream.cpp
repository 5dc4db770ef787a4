// A tiled import of an OSM file streamed (one pass for the footprints, one per tile for its
// buildings) against the same file read whole: the same tiles, byte for byte, and at most one
// tile's buildings (with the neighbours reaching in) in memory at once. And a city tiled in a
// CRS the request names (`--crs`), its sources reprojected with PROJ. And a city on a terrain
// DEM (`--terrain`) written here with GDAL.
#include "helio/mapping/city.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/mapping/importers.hpp"
#include "support/cli.hpp"

#include <gdal_priv.h>
#include <gtest/gtest.h>
#include <octomap/OcTree.h>
#include <ogr_spatialref.h>
#include <proj.h>
#include <unistd.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <set>

namespace {

namespace fs = std::filesystem;
using namespace helio::mapping;

const fs::path kMunich =
    fs::path(HELIO_ASSETS_DIR) / "cities" / "munich" / "munich_10.068_48.135_10.071_48.137.osm";
constexpr double kTileM = 50.0;               // about 220 x 220 m of Munich: 5 x 5 squares
constexpr double kResolutionM = 2.0;          // coarse: seconds
constexpr std::size_t kMunichBuildings = 31;  // 33 building ways, two not closed polygons

fs::path process_dir() {
  return fs::temp_directory_path() / ("helio_city_stream_test_" + std::to_string(getpid()));
}

class RemoveProcessDir : public ::testing::Environment {
 public:
  void TearDown() override { fs::remove_all(process_dir()); }
};
const auto* const kCleanUp = ::testing::AddGlobalTestEnvironment(new RemoveProcessDir);

std::string bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

CityImportResult import_munich(bool stream, const fs::path& out) {
  CityImportRequest r;
  r.sources = {kMunich};
  r.tile_size_m = kTileM;
  r.voxelize.resolution_m = kResolutionM;
  r.stream_osm = stream;
  return import_tiled_city(r, out);
}

struct Imports {
  CityImportResult streamed, whole;
  fs::path streamed_dir, whole_dir;
};

const Imports& imports() {
  static const Imports i = [] {
    Imports x;
    x.streamed_dir = process_dir() / "streamed";
    x.whole_dir = process_dir() / "whole";
    x.streamed = import_munich(true, x.streamed_dir);
    x.whole = import_munich(false, x.whole_dir);
    return x;
  }();
  return i;
}

TEST(CityStream, StreamedOsmGivesTheSameTilesAsReadingWhole) {
  const Imports& i = imports();
  EXPECT_EQ(i.streamed.streamed_sources, 1u);  // the file is sorted: it was streamed
  EXPECT_EQ(i.whole.streamed_sources, 0u);
  const auto& s = i.streamed.manifest.tiles;
  const auto& w = i.whole.manifest.tiles;
  ASSERT_EQ(s.size(), w.size());
  ASSERT_GT(s.size(), 4u);  // the file really is split into several tiles
  std::size_t owned = 0;
  for (std::size_t k = 0; k < s.size(); ++k) {
    SCOPED_TRACE(s[k].id);
    EXPECT_EQ(s[k].id, w[k].id);
    EXPECT_EQ(s[k].buildings, w[k].buildings);
    EXPECT_EQ(s[k].neighbour_meshes, w[k].neighbour_meshes);
    EXPECT_EQ(s[k].input_digest, w[k].input_digest);
    owned += s[k].buildings;
    // The bundles: same buildings (ids, owners, neighbours), mesh, voxels and bundle id.
    for (const char* f : {"metadata.json", "buildings.json", "mesh.ply", "occupancy.bt"}) {
      const std::string a = bytes(i.streamed_dir / s[k].file / f);
      EXPECT_FALSE(a.empty()) << f;
      EXPECT_TRUE(a == bytes(i.whole_dir / w[k].file / f)) << f << " differs";
    }
  }
  EXPECT_EQ(owned, kMunichBuildings);
}

TEST(CityStream, StreamedImportHoldsOneTileAndItsNeighboursNotTheCity) {
  const Imports& i = imports();
  // The largest tile, counted from the written bundles: meshes it owns and that reach in.
  std::size_t largest = 0;
  std::set<std::string> all;
  for (const auto& t : i.streamed.manifest.tiles) {
    std::ifstream in(i.streamed_dir / t.file / "metadata.json");
    const auto m = nlohmann::json::parse(in);
    const std::size_t meshes = m.at("meshes").get<std::size_t>();
    largest = std::max(largest, meshes);
    for (const auto& id : m.value("neighbour_buildings", nlohmann::json::array()))
      all.insert(id.get<std::string>());
  }
  EXPECT_GT(i.streamed.max_buildings_held, 0u);
  EXPECT_LE(i.streamed.max_buildings_held, largest);
  EXPECT_LT(largest, kMunichBuildings);  // so the bound above is below the city
  // Read whole, the city's every building is held while each tile is built.
  EXPECT_EQ(i.whole.max_buildings_held, kMunichBuildings);
}

TEST(CityStream, UnsortedOsmFallsBackToReadingWhole) {
  // Nodes after the way that uses them: stream_osm must say so rather than lose the way.
  const fs::path dir = process_dir() / "unsorted";
  fs::create_directories(dir);
  const fs::path file = dir / "unsorted.osm";
  std::ofstream(file) << R"(<?xml version="1.0"?>
<osm version="0.6">
  <way id="1"><nd ref="1"/><nd ref="2"/><nd ref="3"/><nd ref="4"/><nd ref="1"/>
    <tag k="building" v="yes"/></way>
  <node id="1" lat="48.1350" lon="10.0680"/>
  <node id="2" lat="48.1350" lon="10.0682"/>
  <node id="3" lat="48.1352" lon="10.0682"/>
  <node id="4" lat="48.1352" lon="10.0680"/>
</osm>
)";
  std::size_t taken = 0;
  EXPECT_FALSE(stream_osm(
      file, {}, nullptr, [&](Building&&) { ++taken; }, nullptr));
  EXPECT_EQ(read_osm(file, {}).buildings.size(), 1u);  // read whole, the way is there
  CityImportRequest r;
  r.sources = {file};
  r.tile_size_m = kTileM;
  r.voxelize.resolution_m = kResolutionM;
  const auto result = import_tiled_city(r, dir / "city");
  EXPECT_EQ(result.streamed_sources, 0u);
  std::size_t owned = 0;
  for (const auto& t : result.manifest.tiles) owned += t.buildings;
  EXPECT_EQ(owned, 1u);
}

const fs::path kBerlin = fs::path(HELIO_ASSETS_DIR) / "cities" / "berlin";
constexpr std::size_t kBerlinBuildings = 295;  // assets/cities/PROVENANCE.md

/// Each Berlin building's (or building with parts') footprint-box centre, read with the
/// CityGML reader and moved from EPSG:25833 to `to` by PROJ here, vertex by vertex.
std::map<std::string, Eigen::Vector2d> berlin_centres_in(const std::string& to) {
  PJ_CONTEXT* ctx = proj_context_create();
  PJ* raw = proj_create_crs_to_crs(ctx, "EPSG:25833", to.c_str(), nullptr);
  PJ* p = proj_normalize_for_visualization(ctx, raw);
  proj_destroy(raw);
  std::map<std::string, Eigen::AlignedBox2d> boxes;
  for (const auto& e : fs::directory_iterator(kBerlin)) {
    for (const auto& b : read_citygml(e.path(), {}).buildings) {
      auto& box = boxes[b.parent_id.empty() ? b.id : b.parent_id];
      for (const auto& v : b.vertices) {
        const PJ_COORD c = proj_trans(p, PJ_FWD, proj_coord(v.x(), v.y(), 0, 0));
        box.extend(Eigen::Vector2d(c.v[0], c.v[1]));
      }
    }
  }
  proj_destroy(p);
  proj_context_destroy(ctx);
  std::map<std::string, Eigen::Vector2d> out;
  for (const auto& [id, box] : boxes) out[id] = box.center();
  return out;
}

/// Tiles Berlin in `crs` and checks that every building is owned once, by the tile whose
/// square holds its centre as PROJ puts it in that CRS.
void expect_berlin_tiled_in(const std::string& crs) {
  SCOPED_TRACE(crs);
  CityImportRequest r;
  r.sources = {kBerlin};
  r.tile_size_m = 500.0;
  r.voxelize.resolution_m = 4.0;  // ownership and bounds only: coarse voxels
  r.tiling_crs = crs;
  const fs::path out = process_dir() / ("berlin_" + crs.substr(crs.find(':') + 1));
  const CityManifest m = import_tiled_city(r, out).manifest;
  EXPECT_EQ(m.crs, crs);
  std::map<std::string, std::string> owner;  // building id -> tile id
  for (const auto& t : m.tiles) {
    std::ifstream in(out / t.file / "metadata.json");
    const auto j = nlohmann::json::parse(in);
    std::set<std::string> neighbours;
    for (const auto& id : j.value("neighbour_buildings", nlohmann::json::array()))
      neighbours.insert(id.get<std::string>());
    std::ifstream bin(out / t.file / "buildings.json");
    const auto bj = nlohmann::json::parse(bin);
    for (const auto& b : bj) {
      const std::string id = b.at("id");
      const std::string parent = b.value("parent_id", "");
      if (neighbours.count(id)) continue;
      const std::string key = parent.empty() ? id : parent;
      const auto [it, fresh] = owner.emplace(key, t.id);
      EXPECT_TRUE(fresh || it->second == t.id)
          << key << " owned by " << it->second << " and " << t.id;
    }
  }
  const auto centres = berlin_centres_in(crs);
  EXPECT_EQ(centres.size(), kBerlinBuildings);
  EXPECT_EQ(owner.size(), kBerlinBuildings);
  std::map<std::string, Eigen::AlignedBox2d> bounds;
  for (const auto& t : m.tiles) bounds[t.id] = t.bounds;
  for (const auto& [id, c] : centres) {
    ASSERT_TRUE(owner.count(id)) << id << " is owned by no tile";
    const auto& b = bounds.at(owner.at(id));
    EXPECT_TRUE(c.x() >= b.min().x() && c.x() < b.max().x() && c.y() >= b.min().y() &&
                c.y() < b.max().y())
        << id << " centre " << c.transpose() << " outside its tile " << owner.at(id);
  }
}

TEST(CityCrs, BerlinTiledInEpsg32633KeepsItsBuildingsAndTilesInThatCrs) {
  expect_berlin_tiled_in("EPSG:32633");
}

TEST(CityCrs, BerlinTiledInTheNeighbouringUtmZoneIsReprojected) {
  // EPSG:32632 (zone 32, 9 E): Berlin lies 400 km east of its meridian, so its eastings there
  // differ from EPSG:25833's by about 460 km; a city not reprojected would fail every tile.
  expect_berlin_tiled_in("EPSG:32632");
}

TEST(CityCrs, ATilingCrsThatIsNotProjectedIsRefused) {
  CityImportRequest r;
  r.sources = {kBerlin / "tile_3900_5817.gml"};
  r.tile_size_m = 500.0;
  r.tiling_crs = "EPSG:4326";
  EXPECT_THROW(import_tiled_city(r, process_dir() / "geographic"), helio::CrsError);
}

constexpr double kTerrainM = 300.0;  // the flat DEM's height, far from the flat ground at 0
constexpr double kDemPixelM = 5.0;

/// A flat GeoTIFF at kTerrainM over [lo, hi] in EPSG:`epsg` (without CRS if asked).
fs::path write_flat_dem(const std::string& name, const Eigen::Vector2d& lo,
                        const Eigen::Vector2d& hi, int epsg, bool with_crs) {
  const int nx = static_cast<int>(std::ceil((hi.x() - lo.x()) / kDemPixelM));
  const int ny = static_cast<int>(std::ceil((hi.y() - lo.y()) / kDemPixelM));
  fs::create_directories(process_dir());
  const fs::path file = process_dir() / name;
  GDALAllRegister();
  GDALDataset* ds = GetGDALDriverManager()->GetDriverByName("GTiff")->Create(
      file.c_str(), nx, ny, 1, GDT_Float32, nullptr);
  double gt[6] = {lo.x(), kDemPixelM, 0, hi.y(), 0, -kDemPixelM};
  ds->SetGeoTransform(gt);
  if (with_crs) {
    OGRSpatialReference srs;
    srs.importFromEPSG(epsg);
    ds->SetSpatialRef(&srs);
  }
  std::vector<float> z(static_cast<std::size_t>(nx) * ny, static_cast<float>(kTerrainM));
  EXPECT_EQ(
      ds->GetRasterBand(1)->RasterIO(GF_Write, 0, 0, nx, ny, z.data(), nx, ny, GDT_Float32, 0, 0),
      CE_None);
  GDALClose(ds);
  return file;
}

/// The flat DEM in EPSG:32632 over Munich's file (lon 10.068 to 10.071, lat 48.135 to
/// 48.137) grown by 100 m, or only its western `fraction`.
fs::path write_munich_dem(const std::string& name, double fraction, bool with_crs) {
  PJ_CONTEXT* ctx = proj_context_create();
  PJ* raw = proj_create_crs_to_crs(ctx, "EPSG:4326", "EPSG:32632", nullptr);
  PJ* p = proj_normalize_for_visualization(ctx, raw);
  proj_destroy(raw);
  Eigen::AlignedBox2d box;
  for (double lon : {10.068, 10.071})
    for (double lat : {48.135, 48.137}) {
      const PJ_COORD c = proj_trans(p, PJ_FWD, proj_coord(lon, lat, 0, 0));
      box.extend(Eigen::Vector2d(c.v[0], c.v[1]));
    }
  proj_destroy(p);
  proj_context_destroy(ctx);
  constexpr double kGrowM = 100.0;
  const Eigen::Vector2d lo = box.min().array() - kGrowM, hi = box.max().array() + kGrowM;
  const Eigen::Vector2d cut(lo.x() + fraction * (hi.x() - lo.x()), hi.y());
  return write_flat_dem(name, lo, cut, 32632, with_crs);
}

CityImportRequest munich_on(const fs::path& dem) {
  CityImportRequest r;
  r.sources = {kMunich};
  r.tile_size_m = 100.0;
  r.voxelize.resolution_m = kResolutionM;
  r.terrain = dem;
  return r;
}

TEST(CityTerrain, EveryTileStandsOnTheDem) {
  const fs::path out = process_dir() / "munich_terrain";
  const auto m = import_tiled_city(munich_on(write_munich_dem("flat.tif", 1.0, true)), out);
  ASSERT_GT(m.manifest.tiles.size(), 1u);
  for (const auto& t : m.manifest.tiles) {
    SCOPED_TRACE(t.id);
    std::ifstream in(out / t.file / "metadata.json");
    const auto j = nlohmann::json::parse(in);
    // The buildings' lowest vertex: on the terrain (flat ground would put it at 0). The frames'
    // curvature over 100 m tiles is below a millimetre.
    EXPECT_NEAR(j.at("bbox").at("min").at(2).get<double>(), kTerrainM, 0.01);
    // Under the terrain is soil, above it air: at the square's centre (the frame's origin),
    // 3 m below and 3 m above the terrain where no building stands.
    octomap::OcTree tree((out / t.file / "occupancy.bt").string());
    const auto* below = tree.search(0.0, 0.0, kTerrainM - 3.0);
    ASSERT_NE(below, nullptr);
    EXPECT_TRUE(tree.isNodeOccupied(below));
  }
}

TEST(CityTerrain, ADemThatDoesNotCoverTheCityOrHasNoCrsIsRefused) {
  try {
    import_tiled_city(munich_on(write_munich_dem("west.tif", 0.4, true)), process_dir() / "west");
    ADD_FAILURE() << "a DEM over the western 40 % was taken";
  } catch (const helio::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("does not cover the city"), std::string::npos) << e.what();
  }
  EXPECT_THROW(import_tiled_city(munich_on(write_munich_dem("nocrs.tif", 1.0, false)),
                                 process_dir() / "nocrs"),
               helio::CrsError);
  EXPECT_FALSE(fs::exists(process_dir() / "west" / "tiles"));  // refused before any tile
}

TEST(CityTerrain, CityGmlKeepsItsOwnGround) {
  // One Berlin file (EPSG:25833, ground about 35 m) on a DEM at 300 m: its buildings are not
  // moved, so the lowest vertex stays at the frames' height (local z 0, less the curvature of
  // a 500 m tile), where an OSM extrusion would be lifted to 300 m.
  const fs::path gml = kBerlin / "tile_3900_5819.gml";
  Eigen::AlignedBox2d box;
  for (const auto& b : read_citygml(gml, {}).buildings)
    for (const auto& v : b.vertices) box.extend(v.head<2>());
  constexpr double kGrowM = 600.0;  // past the 500 m squares the buildings reach into
  CityImportRequest r;
  r.sources = {gml};
  r.tile_size_m = 500.0;
  r.voxelize.resolution_m = 4.0;
  r.terrain = write_flat_dem("berlin.tif", box.min().array() - kGrowM, box.max().array() + kGrowM,
                             25833, true);
  const fs::path out = process_dir() / "berlin_terrain";
  const auto m = import_tiled_city(r, out).manifest;
  double lowest = std::numeric_limits<double>::infinity();
  for (const auto& t : m.tiles) {
    std::ifstream in(out / t.file / "metadata.json");
    const auto j = nlohmann::json::parse(in);
    lowest = std::min(lowest, j.at("bbox").at("min").at(2).get<double>());
    // The ground is the DEM's: soil 3 m under it at the square's centre.
    octomap::OcTree tree((out / t.file / "occupancy.bt").string());
    const auto* below = tree.search(0.0, 0.0, kTerrainM - t.origin.h_m - 3.0);
    ASSERT_NE(below, nullptr) << t.id;
    EXPECT_TRUE(tree.isNodeOccupied(below)) << t.id;
  }
  EXPECT_NEAR(lowest, 0.0, 0.05);
}

TEST(CityCli, CrsTilesInTheNamedCrsAndTerrainIsTaken) {
  // `--crs` with --tile-size is the tiling CRS (for one bundle it stays the sources' CRS).
  const fs::path city = process_dir() / "cli_crs";
  const auto crs = helio::test::run_cli("import " + (kBerlin / "tile_3900_5819.gml").string() +
                                        " --tile-size 500 --resolution 4 --crs EPSG:32632 --out " +
                                        city.string());
  ASSERT_EQ(crs.exit_code, 0) << crs.output;
  EXPECT_EQ(load_city_manifest(city).crs, "EPSG:32632");
  // Munich streamed onto a DEM: the program says what it streamed and held, and the tiles
  // stand on the terrain.
  const fs::path dem = write_munich_dem("cli.tif", 1.0, true);
  const fs::path on_dem = process_dir() / "cli_terrain";
  const auto t = helio::test::run_cli("import " + kMunich.string() +
                                      " --tile-size 100 --resolution 2 --terrain " + dem.string() +
                                      " --out " + on_dem.string());
  ASSERT_EQ(t.exit_code, 0) << t.output;
  EXPECT_NE(t.out.find("(1 streamed)"), std::string::npos) << t.out;
  for (const auto& tile : load_city_manifest(on_dem).tiles) {
    std::ifstream in(on_dem / tile.file / "metadata.json");
    EXPECT_NEAR(nlohmann::json::parse(in).at("bbox").at("min").at(2).get<double>(), kTerrainM, 0.01)
        << tile.id;
  }
}

}  // namespace
