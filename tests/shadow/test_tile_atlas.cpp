// Shadows across tile borders: the five real Berlin LoD2 files imported as a city of 250 m tiles,
// each tile's atlas (its per-slot halo moved into its frame) against the exact point test
// (ExactShadow, CGAL's exact predicates) on the same area imported as ONE bundle in the tile's
// frame, at every cell centre, at low sun (5 to 10 degrees, shadows up to ~900 m long) and high.
#include "helio/mapping/city.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/mapping/georeference.hpp"
#include "helio/mapping/importers.hpp"
#include "helio/mapping/units.hpp"
#include "helio/shadow/city_atlas.hpp"
#include "helio/shadow/exact_shadow.hpp"
#include "helio/shadow/sun.hpp"
#include "support/files.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <iostream>
#include <map>
#include <memory>
#include <random>
#include <set>
#include <string>
#include <vector>

namespace helio::shadow {
namespace {

namespace fs = std::filesystem;
using Eigen::Vector3d;

const fs::path kBerlin = fs::path(HELIO_ASSETS_DIR) / "cities" / "berlin";
constexpr double kTileM = 250.0;
constexpr double kVoxelM = 8.0;  // occupancy is not under test: coarse keeps the import short
constexpr double kCellM = 2.0;   // atlas cells
constexpr double kLowSunMinDeg = 5.0;
constexpr double kLowSunMaxDeg = 10.0;
constexpr double kBorderBandM = 20.0;
constexpr std::size_t kBorderPoints = 3000;
// South of the towers' tiles: the 81 m tower of 391500_5819000 (north-east of it) shades it in
// the morning, the 83 m and 75 m towers of 391250_5819000 and 391000_5819000 (north and
// north-west) in the evening. The tile owns no building; one neighbour's mesh reaches in.
const std::string kTile = "391250_5818750";
// A tile with 20 buildings of its own and 22 meshes of neighbours reaching in.
const std::string kBusyTile = "391000_5817750";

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
    atlas_.reset();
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

  /// The slots of the tests: the four low suns and noon, in time order.
  static std::vector<UtcTime> times() {
    std::vector<UtcTime> t = low_times();
    t.push_back(kNoon);
    std::sort(t.begin(), t.end());
    return t;
  }
  static std::vector<UtcTime> low_times() {
    std::vector<UtcTime> t = kMorning;
    t.insert(t.end(), kEvening.begin(), kEvening.end());
    return t;
  }
  /// kTile's atlas at kCellM for times(), built once.
  static const AtlasData& atlas() {
    if (!atlas_) {
      TileAtlasOptions options;
      options.resolution_m = kCellM;
      atlas_ =
          std::make_unique<AtlasData>(build_tile_atlas(city_dir(), city_, kTile, times(), options));
    }
    return *atlas_;
  }

  static void expect_exact_at_every_cell_centre(const std::string& id, const AtlasData& atlas,
                                                const std::vector<UtcTime>& times);

  static std::unique_ptr<test::TempDir> dir_;
  static mapping::CityManifest city_;
  static std::unique_ptr<AtlasData> atlas_;
  static std::map<std::string, std::unique_ptr<mapping::CityBundle>> singles_;
};
std::unique_ptr<test::TempDir> BerlinTiles::dir_;
mapping::CityManifest BerlinTiles::city_;
std::map<std::string, std::unique_ptr<mapping::CityBundle>> BerlinTiles::singles_;
std::unique_ptr<AtlasData> BerlinTiles::atlas_;

/// The exact test at every cell centre of the grid, column by column, cells upwards.
std::vector<std::uint8_t> exact_at_centres(const AtlasGrid& g, const ExactShadow& exact,
                                           const Vector3d& sun) {
  std::vector<Vector3d> centres;
  centres.reserve(g.columns() * g.nz);
  for (std::uint32_t iy = 0; iy < g.ny; ++iy)
    for (std::uint32_t ix = 0; ix < g.nx; ++ix)
      for (std::uint32_t k = 0; k < g.nz; ++k) centres.push_back(g.cell_centre(ix, iy, k));
  return exact.shaded_batch(centres, sun);
}

/// Cells of `shadow` whose state differs from `truth` (exact_at_centres).
std::size_t mismatches(const AtlasGrid& g, const SlotShadow& shadow,
                       const std::vector<std::uint8_t>& truth) {
  std::size_t bad = 0, i = 0;
  for (std::size_t c = 0; c < g.columns(); ++c)
    for (std::uint32_t k = 0; k < g.nz; ++k, ++i) bad += shadow.shaded(c, k) != (truth[i] != 0);
  return bad;
}

/// Tile `id`'s atlas against the exact test on the single bundle at every cell centre of
/// every slot (0 mismatches), and the same with the halo switched off (some mismatches).
void BerlinTiles::expect_exact_at_every_cell_centre(const std::string& id, const AtlasData& atlas,
                                                    const std::vector<UtcTime>& times) {
  const std::vector<UtcTime> low = low_times();
  const mapping::CityBundle own = mapping::load_bundle(city_dir() / tile(id).file);
  EXPECT_EQ(atlas.bundle_id, own.metadata.bundle_id);
  ASSERT_EQ(atlas.slots.size(), times.size());
  const ExactShadow exact(single(id).mesh);
  const ShadowRasterizer own_only(own.mesh, atlas.grid);  // the halo switched off
  std::size_t compared = 0, without_halo = 0;
  for (std::size_t s = 0; s < times.size(); ++s) {
    const Vector3d& sun = atlas.slots[s].sun_enu;
    const SunPosition truth_sun =
        sun_position(atlas.origin.lat_deg, atlas.origin.lon_deg, atlas.origin.h_m, times[s]);
    EXPECT_LT((sun - truth_sun.direction_enu).norm(), 1e-12);
    if (std::find(low.begin(), low.end(), times[s]) != low.end()) {
      EXPECT_GE(elevation_deg(sun), kLowSunMinDeg);
      EXPECT_LE(elevation_deg(sun), kLowSunMaxDeg);
    }
    const std::vector<std::uint8_t> truth = exact_at_centres(atlas.grid, exact, sun);
    compared += truth.size();
    const std::size_t bad = mismatches(atlas.grid, atlas.shadows[s], truth);
    const std::size_t off = mismatches(atlas.grid, own_only.compute(sun), truth);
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

TEST_F(BerlinTiles, TileAtlasEqualsTheExactTestOnOneBundleAtEveryCellCentre) {
  expect_exact_at_every_cell_centre(kTile, atlas(), times());
}

TEST_F(BerlinTiles, ABusyTileEqualsTheExactTestAtLowSun) {
  TileAtlasOptions options;
  options.resolution_m = kCellM;
  const std::vector<UtcTime> low = low_times();
  expect_exact_at_every_cell_centre(
      kBusyTile, build_tile_atlas(city_dir(), city_, kBusyTile, low, options), low);
}

TEST_F(BerlinTiles, TheGridCoversTheSquareAndItsTopIsAboveEverySlotsHalo) {
  const AtlasData& data = atlas();
  const AtlasGrid& g = data.grid;
  const mapping::CityTile& t = tile(kTile);
  const mapping::Georeference to_frame(city_.crs, t.origin);
  Eigen::AlignedBox2d square;
  for (const auto corner : {Eigen::AlignedBox2d::BottomLeft, Eigen::AlignedBox2d::BottomRight,
                            Eigen::AlignedBox2d::TopLeft, Eigen::AlignedBox2d::TopRight}) {
    const Eigen::Vector2d c = t.bounds.corner(corner);
    square.extend(to_frame.to_local(Vector3d(c.x(), c.y(), t.origin.h_m)).head<2>());
  }
  // The square's box in the tile frame, rounded outwards to whole cells, no more.
  EXPECT_LE(g.x_min_m, square.min().x());
  EXPECT_LE(g.y_min_m, square.min().y());
  EXPECT_GE(g.x_max_m(), square.max().x());
  EXPECT_GE(g.y_max_m(), square.max().y());
  EXPECT_GT(g.x_min_m, square.min().x() - g.resolution_m);
  EXPECT_GT(g.y_min_m, square.min().y() - g.resolution_m);
  EXPECT_LT(g.x_max_m(), square.max().x() + g.resolution_m);
  EXPECT_LT(g.y_max_m(), square.max().y() + g.resolution_m);
  EXPECT_EQ(g.resolution_m, kCellM);
  // The ground is the city's (z = 0 of every tile frame) or lower, below all the tile holds.
  EXPECT_LE(g.z0_m, 0.0);
  for (const auto& v : mapping::load_bundle(city_dir() / t.file).mesh.vertices)
    ASSERT_LE(g.z0_m, v.z());
  // One top for all slots, above the highest vertex of every slot's halo.
  for (const AtlasSlot& slot : data.slots) {
    const mapping::CityMesh halo = gather_halo_mesh(city_dir(), city_, kTile, slot.sun_enu, 3000.0);
    for (const auto& v : halo.vertices) ASSERT_LE(v.z(), data.mesh_top_z_m);
  }
  EXPECT_GE(g.z_top_m(), data.mesh_top_z_m + TileAtlasOptions{}.top_margin_m);
}

/// The centre of the atlas cell holding p (docs/atlas.md: a point answers for its cell).
Vector3d centre_of_cell(const AtlasGrid& g, const Vector3d& p) {
  const auto index = [&](double v, double lo) {
    return static_cast<std::uint32_t>(std::floor((v - lo) / g.resolution_m));
  };
  return g.cell_centre(index(p.x(), g.x_min_m), index(p.y(), g.y_min_m), index(p.z(), g.z0_m));
}

TEST_F(BerlinTiles, PointsNearTileBordersAnswerAsTheExactTestAtTheirCellCentre) {
  const AtlasData& data = atlas();
  const fs::path file = dir_->path() / "tile.atlas";
  write_atlas(data, file);
  const Atlas opened = Atlas::open(file, data.bundle_id);
  const ExactShadow exact(single(kTile).mesh);
  const mapping::CityTile& t = tile(kTile);
  const mapping::Georeference to_frame(city_.crs, t.origin);
  const AtlasGrid& g = data.grid;
  std::mt19937_64 rng(13);
  std::uniform_real_distribution<double> along(0, kTileM), band(0, kBorderBandM), unit(0, 1);
  std::size_t agree = 0, shaded = 0;
  for (std::size_t i = 0; i < kBorderPoints; ++i) {
    // A CRS point of the square at most kBorderBandM inside one of its four sides.
    const double a = along(rng), b = band(rng);
    const Eigen::Vector2d offsets[4] = {{a, b}, {a, kTileM - b}, {b, a}, {kTileM - b, a}};
    const Eigen::Vector2d e = t.bounds.min() + offsets[i % 4];
    Vector3d p = to_frame.to_local(Vector3d(e.x(), e.y(), t.origin.h_m));
    p.z() = g.z0_m + unit(rng) * (g.z_top_m() - g.z0_m);
    const std::size_t slot = i % data.slots.size();
    const bool truth = exact.shaded(centre_of_cell(g, p), data.slots[slot].sun_enu);
    agree += opened.lookup(p, slot) == (truth ? Light::kShaded : Light::kSunlit);
    shaded += truth;
  }
  EXPECT_EQ(agree, kBorderPoints);
  EXPECT_GT(shaded, kBorderPoints / 10) << "a sample with hardly any shade tests little";
  std::cout << kBorderPoints << " points within " << kBorderBandM << " m of the borders: " << agree
            << " agree, " << shaded << " shaded\n";
}

/// True when the mesh has a vertex within 1e-6 m of b's first and of b's highest vertex.
bool holds(const mapping::CityMesh& mesh, const mapping::Building& b) {
  const Vector3d first = b.vertices.front();
  const Vector3d top =
      *std::max_element(b.vertices.begin(), b.vertices.end(),
                        [](const Vector3d& u, const Vector3d& v) { return u.z() < v.z(); });
  constexpr double kSameM = 1e-6;
  bool has_first = false, has_top = false;
  for (const auto& v : mesh.vertices) {
    has_first = has_first || (v - first).norm() < kSameM;
    has_top = has_top || (v - top).norm() < kSameM;
  }
  return has_first && has_top;
}

/// Triangles whose centroid (rounded to a millimetre) another triangle already has.
std::size_t duplicated_triangles(const mapping::CityMesh& mesh) {
  std::set<std::array<long long, 3>> seen;
  std::size_t duplicates = 0;
  for (const auto& t : mesh.triangles) {
    const Vector3d c = (mesh.vertices[t[0]] + mesh.vertices[t[1]] + mesh.vertices[t[2]]) / 3.0;
    const std::array<long long, 3> key = {std::llround(c.x() * 1e3), std::llround(c.y() * 1e3),
                                          std::llround(c.z() * 1e3)};
    duplicates += !seen.insert(key).second;
  }
  return duplicates;
}

Vector3d sun_at(const mapping::GeoPoint& o, UtcTime t) {
  return sun_position(o.lat_deg, o.lon_deg, o.h_m, t).direction_enu;
}

TEST_F(BerlinTiles, TheHaloIsPerSlotAFarBuildingUpSunCountsAtLowSunOnly) {
  const mapping::CityBundle& truth = single(kTile);
  const ExactShadow exact(truth.mesh);
  const mapping::CityTile& t = tile(kTile);
  const mapping::CityBundle own = mapping::load_bundle(city_dir() / t.file);
  std::set<std::string> own_ids;
  for (const auto& b : own.buildings) own_ids.insert(b.id);
  const Vector3d low = sun_at(t.origin, kEvening.back());
  const Vector3d high = sun_at(t.origin, kNoon);
  const AtlasGrid& g = atlas().grid;
  const Eigen::AlignedBox2d extent(Eigen::Vector2d(g.x_min_m, g.y_min_m),
                                   Eigen::Vector2d(g.x_max_m(), g.y_max_m()));
  // The buildings the exact test on the single bundle finds between the tile's cells and the
  // low sun, and the farthest of them that the tile does not hold itself.
  std::set<std::uint32_t> blockers;
  constexpr std::uint32_t kEveryKthCell = 3;
  for (std::uint32_t iy = 0; iy < g.ny; iy += kEveryKthCell)
    for (std::uint32_t ix = 0; ix < g.nx; ix += kEveryKthCell)
      for (std::uint32_t k = 0; k < g.nz; k += kEveryKthCell)
        if (const auto b = exact.first_blocker(g.cell_centre(ix, iy, k), low)) blockers.insert(*b);
  const mapping::Building* far = nullptr;
  double far_m = 0;
  for (std::uint32_t b : blockers) {
    const mapping::Building& bld = truth.buildings[b];
    if (own_ids.count(bld.id)) continue;
    Eigen::AlignedBox2d box;
    for (const auto& v : bld.vertices) box.extend(v.head<2>());
    const double d = box.exteriorDistance(extent);
    if (d > far_m) far_m = d, far = &bld;
  }
  ASSERT_NE(far, nullptr);
  EXPECT_GT(far_m, kTileM / 2) << "the farthest blocker is not far up-sun";
  double far_top = -1e9;
  for (const auto& v : far->vertices) far_top = std::max(far_top, v.z());
  // At noon its shadow is shorter than its distance: it cannot shade the tile then.
  EXPECT_LT((far_top - g.z0_m) * high.head<2>().norm() / high.z(), far_m);

  const mapping::CityMesh at_low = gather_halo_mesh(city_dir(), city_, kTile, low, 3000.0);
  const mapping::CityMesh at_high = gather_halo_mesh(city_dir(), city_, kTile, high, 3000.0);
  const mapping::CityMesh capped = gather_halo_mesh(city_dir(), city_, kTile, low, far_m / 2);
  for (std::uint32_t b : blockers)
    EXPECT_TRUE(holds(at_low, truth.buildings[b])) << truth.buildings[b].id;
  EXPECT_FALSE(holds(at_high, *far));
  EXPECT_FALSE(holds(capped, *far)) << "a cap shorter than the distance cuts the shadow";
  EXPECT_LT(at_high.triangles.size(), at_low.triangles.size());
  // Each building once: the tile's neighbour copies are not added again from their owners.
  EXPECT_EQ(duplicated_triangles(truth.mesh), 0u);
  EXPECT_EQ(duplicated_triangles(at_low), 0u);
  std::cout << blockers.size() << " buildings block the " << elevation_deg(low)
            << " deg sun; the farthest, " << far->id << ", " << far_m << " m from the square, "
            << far_top - g.z0_m << " m high; halo " << at_low.triangles.size() << " triangles at "
            << elevation_deg(low) << " deg, " << at_high.triangles.size() << " at "
            << elevation_deg(high) << " deg (own mesh " << own.mesh.triangles.size() << ")\n";
}

TEST_F(BerlinTiles, SunBelowTheHorizonShadesEveryCellWithoutAHalo) {
  const mapping::CityTile& t = tile(kTile);
  const UtcTime midnight = parse_iso8601("2024-06-21T23:00Z");
  const Vector3d sun = sun_at(t.origin, midnight);
  ASSERT_LT(sun.z(), 0);
  TileAtlasOptions coarse;
  coarse.resolution_m = 8.0;
  const AtlasData night = build_tile_atlas(city_dir(), city_, kTile, {midnight}, coarse);
  EXPECT_EQ(night.shadows.at(0).shaded_cells(), night.grid.columns() * night.grid.nz);
  const mapping::CityBundle own = mapping::load_bundle(city_dir() / t.file);
  EXPECT_EQ(gather_halo_mesh(city_dir(), city_, kTile, sun, 3000.0).triangles.size(),
            own.mesh.triangles.size());
}

TEST_F(BerlinTiles, BadInputIsRefusedNamingTheProblem) {
  const std::vector<UtcTime> backwards = {kNoon, kMorning.front()};
  EXPECT_THROW(build_tile_atlas(city_dir(), city_, kTile, backwards), RangeError);
  EXPECT_THROW(build_tile_atlas(city_dir(), city_, kTile, {}), RangeError);
  EXPECT_THROW(build_tile_atlas(city_dir(), city_, "0_0", {kNoon}), InputError);
  EXPECT_THROW(gather_halo_mesh(city_dir(), city_, kTile, Vector3d(0, 0, 1), 0.0), RangeError);
}

}  // namespace
}  // namespace helio::shadow
