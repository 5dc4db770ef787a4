// A city of tiles on the five real Berlin LoD2 files (295 buildings over 1.8 x 1.5 km,
// buildings crossing x = 391000): ownership, neighbours' voxels, the union of the tiles
// against a single-bundle import in each tile's frame, and incremental re-import.
#include "helio/mapping/city.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/mapping/geodesy.hpp"
#include "helio/mapping/georeference.hpp"
#include "helio/mapping/importers.hpp"

#include <gtest/gtest.h>
#include <octomap/OcTree.h>
#include <proj.h>
#include <sys/stat.h>
#include <unistd.h>
#include <nlohmann/json.hpp>

#include <sys/wait.h>
#include <array>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <set>

namespace {

namespace fs = std::filesystem;
using namespace helio::mapping;

const fs::path kBerlin = fs::path(HELIO_ASSETS_DIR) / "cities" / "berlin";
constexpr double kTileM = 500.0;
constexpr double kResolutionM = 2.0;  // coarse enough to keep the test to seconds
constexpr double kBorderX = 391000.0;
constexpr std::size_t kBerlinBuildings = 295;  // assets/cities/PROVENANCE.md
const std::string kWestTile = "390500_5817500";
const std::string kEastTile = "391000_5817500";

fs::path process_dir() {
  return fs::temp_directory_path() / ("helio_city_test_" + std::to_string(getpid()));
}

/// Removes this process's temporary folder when the tests end, whichever ran.
class RemoveProcessDir : public ::testing::Environment {
 public:
  void TearDown() override { fs::remove_all(process_dir()); }
};
const auto* const kCleanUp = ::testing::AddGlobalTestEnvironment(new RemoveProcessDir);

CityImportRequest berlin_request(std::vector<fs::path> sources) {
  CityImportRequest r;
  r.sources = std::move(sources);
  r.tile_size_m = kTileM;
  r.voxelize.resolution_m = kResolutionM;
  return r;
}

const CityTile& tile(const CityManifest& m, const std::string& id) {
  for (const auto& t : m.tiles)
    if (t.id == id) return t;
  throw std::runtime_error("no tile " + id);
}

/// EPSG:25833 position of a geodetic point, through PROJ directly.
class Utm33 {
 public:
  Utm33()
      : ctx_(proj_context_create()),
        p_(proj_create_crs_to_crs(ctx_, "EPSG:4326", "EPSG:25833", nullptr)) {}
  ~Utm33() {
    proj_destroy(p_);
    proj_context_destroy(ctx_);
  }
  Eigen::Vector2d operator()(const GeoPoint& g) const {
    const PJ_COORD r = proj_trans(p_, PJ_FWD, proj_coord(g.lat_deg, g.lon_deg, 0, 0));
    return {r.v[0], r.v[1]};
  }

 private:
  PJ_CONTEXT* ctx_;
  PJ* p_;
};

class BerlinCity : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    fs::remove_all(process_dir());
    city_ = process_dir() / "berlin_city";
    manifest_ = import_tiled_city(berlin_request({kBerlin}), city_).manifest;
  }
  static void TearDownTestSuite() { fs::remove_all(process_dir()); }
  static fs::path city_;
  static CityManifest manifest_;
};
fs::path BerlinCity::city_;
CityManifest BerlinCity::manifest_;

TEST_F(BerlinCity, EveryBuildingBelongsToExactlyOneTile) {
  std::map<std::string, std::string> owner;  // building id -> tile
  std::size_t counted = 0;
  for (const auto& t : manifest_.tiles) {
    const CityBundle b = load_bundle(city_ / t.file);
    const std::set<std::string> neighbours(b.metadata.neighbour_buildings.begin(),
                                           b.metadata.neighbour_buildings.end());
    std::set<std::string> owned;
    for (const auto& m : b.buildings) {
      if (!neighbours.count(m.id)) owned.insert(m.parent_id.empty() ? m.id : m.parent_id);
    }
    for (const auto& id : owned) {
      const auto [it, fresh] = owner.emplace(id, t.id);
      EXPECT_TRUE(fresh) << id << " is owned by " << it->second << " and " << t.id;
    }
    EXPECT_EQ(owned.size(), t.buildings) << t.id;
    counted += t.buildings;
  }
  EXPECT_EQ(owner.size(), kBerlinBuildings);
  EXPECT_EQ(counted, kBerlinBuildings);
  EXPECT_EQ(manifest_.crs, "EPSG:25833");
  EXPECT_EQ(manifest_.sources.size(), 5u);
}

TEST_F(BerlinCity, ABuildingCrossingX391000HasVoxelsInBothTiles) {
  const SourceModel west = read_citygml(kBerlin / "tile_3900_5817.gml", {});
  const CityBundle w = load_bundle(city_ / tile(manifest_, kWestTile).file);
  const CityBundle e = load_bundle(city_ / tile(manifest_, kEastTile).file);
  const Georeference to_w("EPSG:25833", tile(manifest_, kWestTile).origin);
  const Georeference to_e("EPSG:25833", tile(manifest_, kEastTile).origin);
  std::size_t crossing = 0;
  for (const auto& b : west.buildings) {
    double lo = 1e300, hi = -1e300;
    for (const auto& v : b.vertices) lo = std::min(lo, v.x()), hi = std::max(hi, v.x());
    if (!(lo < kBorderX - 2 * kResolutionM && hi > kBorderX + 2 * kResolutionM)) continue;
    ++crossing;
    // Surface vertices well inside either square lie in occupied cells of that square's tile.
    std::size_t in_w = 0, in_e = 0;
    for (const auto& v : b.vertices) {
      if (v.x() < kBorderX - kResolutionM) {
        EXPECT_EQ(w.occupancy->state(to_w.to_local(v)), CellState::kOccupied) << b.id;
        ++in_w;
      } else if (v.x() > kBorderX + kResolutionM) {
        EXPECT_EQ(e.occupancy->state(to_e.to_local(v)), CellState::kOccupied) << b.id;
        ++in_e;
      }
    }
    EXPECT_GT(in_w, 0u);
    EXPECT_GT(in_e, 0u);
  }
  EXPECT_GT(crossing, 0u) << "the Berlin files have buildings across x = 391000";
  std::cout << crossing << " buildings of tile_3900_5817.gml cross x = 391000\n";
}

/// Cells of `tile` whose centres lie in its square: the tile's state against the truth's.
std::size_t compare_square(const CityTile& t, const CityBundle& tiled, const CityBundle& truth,
                           std::size_t& compared) {
  const LocalFrame frame(t.origin);
  const Utm33 utm;
  const auto tb = tiled.occupancy->bounds(), rb = truth.occupancy->bounds();
  const double r = kResolutionM;
  std::size_t mismatches = 0;
  for (double x = tb.min().x() + r / 2; x < tb.max().x(); x += r)
    for (double y = tb.min().y() + r / 2; y < tb.max().y(); y += r) {
      const Eigen::Vector2d crs = utm(frame.to_geodetic(Eigen::Vector3d(x, y, 0)));
      if (!(crs.array() >= t.bounds.min().array()).all() ||
          !(crs.array() < t.bounds.max().array()).all())
        continue;
      // Above the tile's highest roof both are free air by construction; not compared.
      const double top = std::min(tb.max().z(), tiled.metadata.bbox.max().z() + 2 * r);
      for (double z = tb.min().z() + r / 2; z < top; z += r) {
        const Eigen::Vector3d p(x, y, z);
        const CellState s = tiled.occupancy->state(p);
        EXPECT_NE(s, CellState::kUnknown);  // a tile maps its whole square
        if (!rb.contains(p)) continue;
        ++compared;
        mismatches += s != truth.occupancy->state(p);
      }
    }
  return mismatches;
}

TEST_F(BerlinCity, UnionOfTilesEqualsASingleImportAtCellCentres) {
  std::vector<LoadedSource> all;
  for (const auto& p : expand_sources({kBerlin})) all.push_back(read_source(p, {}));
  for (const auto& id : {kWestTile, kEastTile}) {
    const CityTile& t = tile(manifest_, id);
    ImportRequest single;  // the independent truth: one bundle of every file, no tiling
    single.voxelize.resolution_m = kResolutionM;
    single.frame_origin = t.origin;
    std::vector<LoadedSource> copy = all;
    const CityBundle truth = import_sources(std::move(copy), single);
    std::size_t compared = 0;
    EXPECT_EQ(compare_square(t, load_bundle(city_ / t.file), truth, compared), 0u) << id;
    EXPECT_GT(compared, 1000000u) << id;
    std::cout << "tile " << id << ": " << compared << " cells compared\n";
  }
}

struct FileStamp {
  ino_t inode;
  bool operator==(const FileStamp& o) const { return inode == o.inode; }
};

FileStamp stamp(const fs::path& p) {
  struct stat st {};
  EXPECT_EQ(stat(p.c_str(), &st), 0) << p;
  return {st.st_ino};
}

TEST(CityImport, RebuildsOnlyTheTilesAChangedSourceTouches) {
  const fs::path dir = process_dir() / "incremental";
  fs::remove_all(dir);
  fs::create_directories(dir / "src");
  const std::vector<std::string> files = {"tile_3900_5817.gml", "tile_3900_5819.gml",
                                          "tile_3910_5819.gml"};
  std::ofstream list(dir / "src" / "sources.list");
  list << "# three of the Berlin files\n";
  for (const auto& f : files) {
    fs::copy_file(kBerlin / f, dir / "src" / f);
    list << f << "\n";
  }
  list.close();
  const fs::path city = dir / "city";
  const auto first = import_tiled_city(berlin_request({dir / "src" / "sources.list"}), city);
  ASSERT_GT(first.manifest.tiles.size(), 2u);
  EXPECT_EQ(first.tiles_rebuilt, first.manifest.tiles.size());
  std::map<std::string, FileStamp> before;
  for (const auto& t : first.manifest.tiles) before[t.id] = stamp(city / t.file / "metadata.json");

  const auto again = import_tiled_city(berlin_request({dir / "src" / "sources.list"}), city);
  EXPECT_EQ(again.tiles_rebuilt, 0u);

  const fs::path changed = dir / "src" / "tile_3900_5819.gml";
  std::ofstream(changed, std::ios::app) << "<!-- edited -->\n";
  const auto third = import_tiled_city(berlin_request({dir / "src" / "sources.list"}), city);
  std::size_t touched = 0;
  for (const auto& t : third.manifest.tiles) {
    const bool uses =
        std::find(t.sources.begin(), t.sources.end(), changed.string()) != t.sources.end();
    touched += uses;
    EXPECT_EQ(stamp(city / t.file / "metadata.json") == before.at(t.id), !uses) << t.id;
  }
  EXPECT_GT(touched, 0u);
  EXPECT_LT(touched, third.manifest.tiles.size());
  EXPECT_EQ(third.tiles_rebuilt, touched);

  // A source dropped: the tiles only it had leave the manifest and the disk.
  const fs::path dropped = dir / "src" / "tile_3910_5819.gml";
  const auto fourth =
      import_tiled_city(berlin_request({dir / "src" / "tile_3900_5817.gml", changed}), city);
  std::set<std::string> kept;
  for (const auto& t : fourth.manifest.tiles) kept.insert(t.id);
  std::size_t gone = 0;
  for (const auto& t : third.manifest.tiles) {
    if (kept.count(t.id)) continue;
    ++gone;
    EXPECT_EQ(t.sources, std::vector<std::string>{dropped.string()}) << t.id;
    EXPECT_FALSE(fs::exists(city / t.file)) << t.id;
  }
  EXPECT_GT(gone, 0u);
  fs::remove_all(dir);
}

TEST(CityImport, RefusesABadTileSizeMixedCrsAndMissingSources) {
  CityImportRequest r = berlin_request({kBerlin / "tile_3900_5819.gml"});
  r.tile_size_m = 10.0;
  EXPECT_THROW(import_tiled_city(r, process_dir() / "bad"), helio::RangeError);
  r = berlin_request(
      {kBerlin / "tile_3900_5819.gml",
       fs::path(HELIO_ASSETS_DIR) / "cities" / "zurich" / "zurich_subset_lod2.city.json"});
  EXPECT_THROW(import_tiled_city(r, process_dir() / "bad"), helio::CrsError);
  EXPECT_THROW(expand_sources({kBerlin / "no_such_file.gml"}), helio::InputError);
}

TEST(CityImport, AnOsmSourceIsTiledInTheUtmZoneOfItsCentre) {
  // Munich, 10.07 E 48.14 N: UTM zone 32 north (EPSG:32632).
  const fs::path osm =
      fs::path(HELIO_ASSETS_DIR) / "cities" / "munich" / "munich_10.068_48.135_10.071_48.137.osm";
  CityImportRequest r = berlin_request({osm});
  r.tile_size_m = 100.0;
  const auto city = import_tiled_city(r, process_dir() / "munich").manifest;
  EXPECT_EQ(city.crs, "EPSG:32632");
  std::size_t owned = 0;
  for (const auto& t : city.tiles) {
    owned += t.buildings;
    // The tile's frame origin lies in its square: projected back through PROJ directly.
    PJ_CONTEXT* ctx = proj_context_create();
    PJ* p = proj_create_crs_to_crs(ctx, "EPSG:4326", "EPSG:32632", nullptr);
    const PJ_COORD c = proj_trans(p, PJ_FWD, proj_coord(t.origin.lat_deg, t.origin.lon_deg, 0, 0));
    proj_destroy(p);
    proj_context_destroy(ctx);
    EXPECT_NEAR(c.v[0], t.bounds.center().x(), 1e-3) << t.id;
    EXPECT_NEAR(c.v[1], t.bounds.center().y(), 1e-3) << t.id;
  }
  ImportRequest single;
  single.sources = {osm};
  single.voxelize.resolution_m = kResolutionM;
  EXPECT_EQ(owned, import_city(single).metadata.buildings);
  // PROVENANCE.md: 33 building ways, of which the reader skips two that are no closed polygon
  // (it warns, naming w275490779 and w275490781).
  EXPECT_EQ(owned, 31u);
}

/// `helio import --tile-size` and `helio info CITY --json` as a user runs them.
int run(const std::string& args, std::string& output) {
  const std::string cmd = std::string(HELIO_CLI_PATH) + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  std::array<char, 4096> buf{};
  while (p && std::fgets(buf.data(), buf.size(), p)) output += buf.data();
  const int status = p ? pclose(p) : -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(CityCli, ImportWritesACityThatInfoListsWithBoundsAndIds) {
  const fs::path city = process_dir() / "cli_city";
  fs::remove_all(city);
  std::string out;
  ASSERT_EQ(run("import " + (kBerlin / "tile_3900_5817.gml").string() + " " +
                    (kBerlin / "tile_3900_5819.gml").string() +
                    " --tile-size 500 --resolution 2 --out " + city.string(),
                out),
            0)
      << out;
  std::string info;
  ASSERT_EQ(run("info " + city.string() + " --json", info), 0) << info;
  const auto j = nlohmann::json::parse(info.substr(info.find('{')));
  EXPECT_EQ(j.at("crs"), "EPSG:25833");
  EXPECT_EQ(j.at("tile_size"), 500.0);
  std::size_t buildings = 0;
  for (const auto& t : j.at("tiles")) {
    const double x0 = t.at("bounds").at("min").at(0), y0 = t.at("bounds").at("min").at(1);
    EXPECT_EQ(t.at("bounds").at("max").at(0).get<double>() - x0, 500.0);
    EXPECT_EQ(t.at("id").get<std::string>(),
              std::to_string(std::llround(x0)) + "_" + std::to_string(std::llround(y0)));
    EXPECT_TRUE(fs::exists(city / t.at("file").get<std::string>() / "metadata.json"));
    buildings += t.at("buildings").get<std::size_t>();
  }
  EXPECT_EQ(buildings, 18u + 4u);  // the two files' buildings, PROVENANCE.md
  // A tile is a normal bundle: info reads it as one.
  std::string tile_info;
  EXPECT_EQ(
      run("info " + (city / j.at("tiles").at(0).at("file").get<std::string>()).string(), tile_info),
      0)
      << tile_info;
  EXPECT_NE(tile_info.find("city bundle"), std::string::npos);
  // A terrain a city does not take (a mesh, not a raster DEM) is refused by name, and nothing
  // is written.
  std::string refused;
  const std::string small = (kBerlin / "tile_3900_5819.gml").string();
  EXPECT_NE(run("import " + small + " --tile-size 500 --terrain " + small + " --out " +
                    (process_dir() / "refused").string(),
                refused),
            0);
  EXPECT_NE(refused.find("--terrain"), std::string::npos) << refused;
  EXPECT_FALSE(fs::exists(process_dir() / "refused"));
  fs::remove_all(process_dir());
}

}  // namespace
