// A tiled import of an OSM file streamed (one pass for the footprints, one per tile for its
// buildings) against the same file read whole: the same tiles, byte for byte, and at most one
// tile's buildings (with the neighbours reaching in) in memory at once.
#include "helio/mapping/city.hpp"
#include "helio/mapping/importers.hpp"

#include <gtest/gtest.h>
#include <unistd.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <fstream>
#include <iterator>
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
    for (const auto& id : m.at("neighbour_buildings")) all.insert(id.get<std::string>());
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

}  // namespace
