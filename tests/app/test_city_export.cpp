// Exporting a whole city: every building once, in one frame, where PROJ puts it. Three real
// Berlin LoD2 files (assets/cities/berlin), two of them with buildings across x = 391000,
// imported as 500 m tiles; the truth is a single-bundle import of the same files in the frame
// of the export's tile (ImportRequest::frame_origin: PROJ from the sources' coordinates).
#include "helio/app/city_export.hpp"
#include "helio/mapping/bundle.hpp"
#include "helio/mapping/city.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/mapping/importers.hpp"
#include "support/cli.hpp"
#include "support/files.hpp"

#include <gtest/gtest.h>

#include <map>

namespace {

namespace fs = std::filesystem;
using namespace helio;

const fs::path kBerlin = fs::path(HELIO_ASSETS_DIR) / "cities" / "berlin";
constexpr double kTileM = 500.0;
constexpr double kVoxelM = 4.0;  // occupancy is not under test here
/// PROJ and the rigid move between tile frames agree to rounding (docs/city.md, "Geodesy").
constexpr double kSameVertexM = 1e-6;

std::vector<fs::path> sources() {
  return {kBerlin / "tile_3900_5817.gml", kBerlin / "kreuzberg_3910_5817.gml",
          kBerlin / "tile_3910_5819.gml"};
}

TEST(CityExport, EveryBuildingOnceWherePROJPutsItInTheChosenFrame) {
  test::TempDir dir("helio_city_export_");
  mapping::CityImportRequest request;
  request.sources = sources();
  request.tile_size_m = kTileM;
  request.voxelize.resolution_m = kVoxelM;
  const auto city = mapping::import_tiled_city(request, dir.path() / "city").manifest;
  ASSERT_GT(city.tiles.size(), 3u);

  const app::CityExport exported = app::city_export_meshes(dir.path() / "city");
  EXPECT_EQ(exported.tiles, city.tiles.size());
  EXPECT_EQ(exported.frame_tile, app::central_tile(city));

  mapping::ImportRequest single;
  single.sources = sources();
  single.voxelize.resolution_m = kVoxelM;
  single.frame_origin = exported.origin;
  const mapping::CityBundle truth = mapping::import_city(single);

  std::map<std::string, const mapping::ExportMesh*> by_id;
  for (const auto& m : exported.meshes) {
    EXPECT_TRUE(by_id.emplace(m.name, &m).second) << m.name << " exported twice";
  }
  ASSERT_EQ(by_id.size(), truth.buildings.size());
  std::size_t from_other_tiles = 0;
  for (const auto& b : truth.buildings) {
    const auto it = by_id.find(b.id);
    ASSERT_NE(it, by_id.end()) << b.id << " missing";
    const auto& m = *it->second;
    ASSERT_EQ(m.vertices.size(), b.vertices.size()) << b.id;
    ASSERT_EQ(m.triangles.size(), b.triangles.size()) << b.id;
    double worst = 0;
    for (std::size_t i = 0; i < b.vertices.size(); ++i)
      worst = std::max(worst, (m.vertices[i] - b.vertices[i]).norm());
    EXPECT_LT(worst, kSameVertexM) << b.id;
    const auto tile = std::get<std::string>(m.attributes.at(0).second);
    if (tile != exported.frame_tile) ++from_other_tiles;
  }
  // The frame matters: most buildings come from other tiles' frames, hundreds of metres away.
  EXPECT_GT(from_other_tiles, truth.buildings.size() / 2);
}

TEST(CityExport, TheCommandWritesAViewerFileOfTheCityAndRefusesAnUnknownTile) {
  test::TempDir dir("helio_city_export_cli_");
  mapping::CityImportRequest request;
  request.sources = {kBerlin / "tile_3900_5817.gml"};
  request.tile_size_m = kTileM;
  request.voxelize.resolution_m = kVoxelM;
  mapping::import_tiled_city(request, dir.path() / "city");
  mapping::ImportRequest single;
  single.sources = request.sources;
  single.voxelize.resolution_m = kVoxelM;
  const std::size_t meshes = mapping::import_city(single).buildings.size();

  const auto glb = dir.path() / "city.glb";
  const auto ok =
      test::run_cli("export '" + (dir.path() / "city").string() + "' --out '" + glb.string() + "'");
  ASSERT_EQ(ok.exit_code, 0) << ok.output;
  EXPECT_TRUE(fs::is_regular_file(glb));
  mapping::ImportOptions y_up;  // glTF is y-up (mesh_export.hpp)
  y_up.up_axis = mapping::UpAxis::kY;
  y_up.origin = mapping::GeoPoint{};  // the reader wants a georeference; positions are unused
  EXPECT_EQ(mapping::read_mesh(glb, y_up).buildings.size(), meshes);  // one object a mesh

  const auto bad =
      test::run_cli("export '" + (dir.path() / "city").string() + "' --frame-tile 1_2 --out '" +
                    (dir.path() / "x.glb").string() + "'");
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.output.find("no tile '1_2'"), std::string::npos) << bad.output;
  EXPECT_FALSE(fs::exists(dir.path() / "x.glb"));
}

}  // namespace
