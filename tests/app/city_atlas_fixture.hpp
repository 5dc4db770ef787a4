// A small real city and its city atlas for the city-serving tests: two Berlin LoD2 files
// imported as 500 m tiles at 4 m voxels (6 tiles), and per tile two atlas units (slots 0-1 and
// 2-3 of four slots, 2 h apart on 2026-06-21) built with shadow::build_atlas over the tile
// bundle's mesh on the tile's square, written in the layout of shadow/city_atlas.hpp. Built
// once per test program (about 3 s) into a temporary folder removed at exit.
#pragma once

#include "helio/mapping/bundle.hpp"
#include "helio/mapping/city.hpp"
#include "helio/mapping/files.hpp"
#include "helio/mapping/georeference.hpp"
#include "helio/shadow/atlas.hpp"
#include "helio/shadow/city_atlas.hpp"
#include "support/files.hpp"

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace helio::app::test {

inline constexpr double kFixtureTileSizeM = 500.0;
inline constexpr double kFixtureVoxelM = 4.0;
inline constexpr double kFixtureAtlasCellM = 4.0;
inline constexpr double kFixtureStepS = 7200.0;
inline constexpr std::size_t kFixtureSlots = 4;
inline constexpr std::size_t kFixtureSlotsPerUnit = 2;
/// 2026-06-21T08:00:00Z, the first slot.
inline constexpr double kFixtureStartUnixS = 1782028800.0;

struct CityAtlasFixture {
  helio::test::TempDir dir{"helio_city_atlas_"};
  std::filesystem::path city, atlas;
  mapping::CityManifest manifest;
  shadow::CityAtlasManifest atlas_manifest;
};

/// The tile's square (CRS) in the tile's frame: the box of its corners converted by PROJ
/// (the square is turned by the meridian convergence), grown by `border_m`.
inline Eigen::AlignedBox2d square_in_tile_frame(const std::string& crs,
                                                const mapping::CityTile& tile, double border_m) {
  const mapping::Georeference g(crs, tile.origin);
  Eigen::AlignedBox2d box;
  for (int c = 0; c < 4; ++c) {
    const Eigen::Vector2d corner =
        tile.bounds.corner(static_cast<Eigen::AlignedBox2d::CornerType>(c));
    box.extend(g.to_local({corner.x(), corner.y(), tile.origin.h_m}).head<2>());
  }
  box.min().array() -= border_m;
  box.max().array() += border_m;
  return box;
}

inline void build_fixture(CityAtlasFixture& f) {
  namespace fs = std::filesystem;
  f.city = f.dir.path() / "city";
  f.atlas = f.dir.path() / "atlas";
  mapping::CityImportRequest req;
  const fs::path berlin = fs::path(HELIO_ASSETS_DIR) / "cities" / "berlin";
  req.sources = {berlin / "kreuzberg_3910_5817.gml", berlin / "tile_3900_5817.gml"};
  req.tile_size_m = kFixtureTileSizeM;
  req.voxelize.resolution_m = kFixtureVoxelM;
  f.manifest = mapping::import_tiled_city(req, f.city).manifest;

  shadow::CityAtlasManifest& am = f.atlas_manifest;
  am.city_digest = helio::sha256_file(f.city / mapping::kCityManifestFile);
  am.crs = f.manifest.crs;
  am.tile_size_m = f.manifest.tile_size_m;
  am.step_s = kFixtureStepS;
  am.resolution_m = kFixtureAtlasCellM;
  for (std::size_t s = 0; s < kFixtureSlots; ++s)
    am.slot_times.push_back(shadow::UtcTime{kFixtureStartUnixS + s * kFixtureStepS});
  for (const mapping::CityTile& tile : f.manifest.tiles) {
    const mapping::CityBundle bundle = mapping::load_bundle(f.city / tile.file);
    shadow::AtlasGridOptions go;
    go.extent = square_in_tile_frame(f.manifest.crs, tile, 2 * kFixtureAtlasCellM);
    go.resolution_m = kFixtureAtlasCellM;
    const Eigen::AlignedBox3d bbox =
        bundle.metadata.bbox.isEmpty()
            ? Eigen::AlignedBox3d(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, 1))
            : bundle.metadata.bbox;
    for (std::size_t first = 0; first < kFixtureSlots; first += kFixtureSlotsPerUnit) {
      std::vector<shadow::AtlasSlot> slots;
      for (std::size_t s = first; s < first + kFixtureSlotsPerUnit; ++s)
        slots.push_back(
            shadow::daylight_slots(tile.origin, am.slot_times[s], am.slot_times[s], kFixtureStepS)
                .at(0));
      const shadow::AtlasData data = shadow::build_atlas(
          bundle.mesh, bundle.metadata.bundle_id, tile.origin, bbox, slots, go, kFixtureStepS);
      shadow::CityAtlasUnit unit;
      unit.tile_id = tile.id;
      unit.first_slot = first;
      unit.slot_count = kFixtureSlotsPerUnit;
      unit.file = "tiles/" + tile.id + "/" + std::to_string(first) + "_" +
                  std::to_string(kFixtureSlotsPerUnit) + ".atlas";
      fs::create_directories((f.atlas / unit.file).parent_path());
      shadow::write_atlas(data, f.atlas / unit.file);
      unit.sha256 = helio::sha256_file(f.atlas / unit.file);
      unit.bytes = fs::file_size(f.atlas / unit.file);
      am.units.push_back(unit);
    }
  }
  shadow::write_city_atlas_manifest(am, f.atlas);
}

/// The fixture, built on first use.
inline const CityAtlasFixture& city_atlas_fixture() {
  static const std::unique_ptr<CityAtlasFixture> f = [] {
    auto p = std::make_unique<CityAtlasFixture>();
    build_fixture(*p);
    return p;
  }();
  return *f;
}

}  // namespace helio::app::test
