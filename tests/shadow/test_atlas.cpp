// Shadow atlas: hand-computed shadows, agreement with ExactShadow (CGAL exact predicates) at
// every cell centre of random scenes, the point and time rules, and the file format.
#include "helio/mapping/errors.hpp"
#include "helio/mapping/georeference.hpp"
#include "helio/mapping/importers.hpp"
#include "helio/mapping/units.hpp"
#include "helio/shadow/atlas.hpp"
#include "helio/shadow/exact_shadow.hpp"
#include "helio/shadow/sun.hpp"

#include <gtest/gtest.h>
#include <openssl/evp.h>
#include <zlib.h>
#include <nlohmann/json.hpp>

#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>

namespace helio::shadow {
namespace {

using Eigen::Vector3d;
namespace fs = std::filesystem;

/// Appends a closed box (12 triangles) rotated by `yaw` about its south-west corner; `inward`
/// reverses every triangle (a closed mesh oriented the other way round).
void add_box(mapping::CityMesh& mesh, const Vector3d& lo, const Vector3d& size,
             std::uint32_t building, double yaw = 0, bool inward = false) {
  const auto base = static_cast<std::uint32_t>(mesh.vertices.size());
  const double c = std::cos(yaw), s = std::sin(yaw);
  for (int i = 0; i < 8; ++i) {
    const double dx = (i & 1) ? size.x() : 0, dy = (i & 2) ? size.y() : 0;
    mesh.vertices.emplace_back(lo.x() + c * dx - s * dy, lo.y() + s * dx + c * dy,
                               (i & 4) ? lo.z() + size.z() : lo.z());
  }
  const std::uint32_t f[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                                  {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (const auto& t : f) {
    if (inward) {
      mesh.triangles.push_back({base + t[0], base + t[2], base + t[1]});
    } else {
      mesh.triangles.push_back({base + t[0], base + t[1], base + t[2]});
    }
    mesh.triangle_building.push_back(building);
  }
}

Vector3d sun_dir(double az_deg, double el_deg) {
  const double az = deg_to_rad(az_deg), el = deg_to_rad(el_deg);
  return {std::sin(az) * std::cos(el), std::cos(az) * std::cos(el), std::sin(el)};
}

Eigen::AlignedBox3d mesh_box(const mapping::CityMesh& mesh) {
  Eigen::AlignedBox3d b;
  for (const auto& v : mesh.vertices) b.extend(v);
  return b;
}

/// Random city: closed boxes (some rotated, some inward-oriented, some outside the extent
/// [0, 60]^2) and loose random triangles (open "buildings").
mapping::CityMesh random_scene(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> U(0, 1);
  mapping::CityMesh mesh;
  std::uint32_t b = 0;
  for (int i = 0; i < 10; ++i) {
    add_box(mesh, {U(rng) * 90 - 15, U(rng) * 90 - 15, U(rng) * 2},
            {2 + U(rng) * 14, 2 + U(rng) * 14, 2 + U(rng) * 35}, b++,
            i % 3 == 0 ? U(rng) * std::numbers::pi : 0, i % 4 == 1);
  }
  for (int i = 0; i < 12; ++i) {
    const Vector3d c(U(rng) * 70 - 5, U(rng) * 70 - 5, U(rng) * 30);
    const auto base = static_cast<std::uint32_t>(mesh.vertices.size());
    for (int k = 0; k < 3; ++k) {
      mesh.vertices.push_back(c + Vector3d(U(rng) * 16 - 8, U(rng) * 16 - 8, U(rng) * 16 - 8));
    }
    mesh.triangles.push_back({base, base + 1, base + 2});
    mesh.triangle_building.push_back(b++);
  }
  return mesh;
}

/// Counts cells where the atlas and ExactShadow disagree (all cell centres of the grid).
std::size_t disagreements(const AtlasGrid& g, const SlotShadow& slot, const ExactShadow& exact,
                          const Vector3d& sun, std::size_t& shaded) {
  std::vector<Vector3d> pts;
  pts.reserve(g.columns() * g.nz);
  for (std::uint32_t iy = 0; iy < g.ny; ++iy)
    for (std::uint32_t ix = 0; ix < g.nx; ++ix)
      for (std::uint32_t k = 0; k < g.nz; ++k) pts.push_back(g.cell_centre(ix, iy, k));
  const auto truth = exact.shaded_batch(pts, sun);
  std::size_t bad = 0, i = 0;
  shaded = 0;
  for (std::uint32_t iy = 0; iy < g.ny; ++iy)
    for (std::uint32_t ix = 0; ix < g.nx; ++ix)
      for (std::uint32_t k = 0; k < g.nz; ++k, ++i) {
        const bool mine = slot.shaded(std::size_t{iy} * g.nx + ix, k);
        shaded += truth[i];
        if (mine != (truth[i] == 1)) ++bad;
      }
  return bad;
}

fs::path temp_dir() {
  const fs::path d = fs::temp_directory_path() / ("helio_atlas_test_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

TEST(Atlas, BoxShadowMatchesHandComputation) {
  // Box x in [0, 10], y in [0.25, 10.25], z in [0, 20]; sun due south at 45 deg elevation.
  // A cell centre (x, y, z) north of the box is shaded iff its ray, rising 1 m per metre
  // southwards, meets the north wall (y = 10.25) at or below the roof: z + (y - 10.25) <= 20.
  // So the ground shadow (z = 0.5) reaches y = 29.75, and at height h the shadow extends
  // 20 - h metres north of the wall. Cells inside the box are shaded (the ray leaves it
  // through a wall or the roof). y + z at cell centres is an integer: no ties with 30.25.
  mapping::CityMesh mesh;
  add_box(mesh, {0, 0.25, 0}, {10, 10, 20}, 0);
  AtlasGridOptions opt;
  opt.extent = Eigen::AlignedBox2d(Eigen::Vector2d(-5, -5), Eigen::Vector2d(15, 40));
  opt.z0_m = 0;
  opt.top_m = 25;
  const AtlasGrid g = make_grid(mesh_box(mesh), opt);
  ASSERT_EQ(g.nx, 20u);
  ASSERT_EQ(g.ny, 45u);
  ASSERT_EQ(g.nz, 25u);
  const ShadowRasterizer raster(mesh, g);
  EXPECT_EQ(raster.closed_buildings(), 1u);
  const SlotShadow slot = raster.compute(sun_dir(180, 45));
  for (std::uint32_t iy = 0; iy < g.ny; ++iy)
    for (std::uint32_t ix = 0; ix < g.nx; ++ix)
      for (std::uint32_t k = 0; k < g.nz; ++k) {
        const Vector3d c = g.cell_centre(ix, iy, k);
        const bool in_x = c.x() > 0 && c.x() < 10;
        const bool inside = in_x && c.y() >= 0.25 && c.y() <= 10.25 && c.z() <= 20;
        const bool behind = in_x && c.y() > 10.25 && c.z() + (c.y() - 10.25) <= 20;
        ASSERT_EQ(slot.shaded(std::size_t{iy} * g.nx + ix, k), inside || behind)
            << "cell centre " << c.transpose();
      }
  // Column x = 5.5, y = 20.5 (10.25 m north of the wall): shaded from the ground up to
  // z <= 9.75, i.e. cells 0..9, one range [0, 10).
  const auto col = slot.column(std::size_t{25} * g.nx + 10);
  ASSERT_EQ(col.size(), 1u);
  EXPECT_EQ(col[0], (CellRange{0, 10}));
}

TEST(Atlas, AgreesWithExactShadowAtEveryCellCentre) {
  std::mt19937_64 rng(2026);
  std::uniform_real_distribution<double> U(0, 1);
  const double resolutions[] = {2.3, 1.0, 0.7};
  std::size_t total_shaded = 0, total_cells = 0;
  for (int scene = 0; scene < 6; ++scene) {
    const mapping::CityMesh mesh = random_scene(rng);
    const ExactShadow exact(mesh);
    AtlasGridOptions opt;
    const double res = resolutions[scene % 3];
    opt.resolution_m = res;
    // Extent smaller than the mesh: shadows cast from outside must count.
    const double side = res > 2 ? 60 : (res < 1 ? 25 : 36);
    opt.extent = Eigen::AlignedBox2d(Eigen::Vector2d(0.3, -0.2), Eigen::Vector2d(side, side));
    opt.z0_m = 0;
    opt.top_m = 40;
    const AtlasGrid g = make_grid(mesh_box(mesh), opt);
    const ShadowRasterizer raster(mesh, g);
    for (int k = 0; k < 2; ++k) {
      const Vector3d s = sun_dir(U(rng) * 360, 8 + U(rng) * 75);
      const SlotShadow slot = raster.compute(s);
      std::size_t shaded = 0;
      EXPECT_EQ(disagreements(g, slot, exact, s, shaded), 0u)
          << "scene " << scene << " sun " << s.transpose() << " res " << res;
      EXPECT_EQ(slot.shaded_cells(), shaded);
      total_shaded += shaded;
      total_cells += g.columns() * g.nz;
    }
  }
  // Non-trivial scenes: neither all lit nor all shaded.
  EXPECT_GT(total_shaded, total_cells / 50);
  EXPECT_LT(total_shaded, total_cells / 2);
}

TEST(Atlas, OpenAndInwardMeshesUseAllTheirTriangles) {
  // The same box as a closed outward mesh, a closed inward mesh, and open (roof removed):
  // each must agree with ExactShadow at every cell centre.
  for (int variant = 0; variant < 3; ++variant) {
    mapping::CityMesh mesh;
    add_box(mesh, {10.2, 10.1, 0}, {8, 6, 15}, 0, 0.4, variant == 1);
    if (variant == 2) {
      mesh.triangles.erase(mesh.triangles.begin() + 2, mesh.triangles.begin() + 4);
      mesh.triangle_building.resize(mesh.triangles.size());
    }
    const ExactShadow exact(mesh);
    AtlasGridOptions opt;
    opt.extent = Eigen::AlignedBox2d(Eigen::Vector2d(0, 0), Eigen::Vector2d(50, 50));
    opt.z0_m = 0;
    opt.top_m = 20;
    const AtlasGrid g = make_grid(mesh_box(mesh), opt);
    const ShadowRasterizer raster(mesh, g);
    EXPECT_EQ(raster.closed_buildings(), variant == 2 ? 0u : 1u);
    for (const Vector3d& s : {sun_dir(200, 30), sun_dir(75, 55)}) {
      std::size_t shaded = 0;
      EXPECT_EQ(disagreements(g, raster.compute(s), exact, s, shaded), 0u) << variant;
      EXPECT_GT(shaded, 0u);
    }
  }
}

TEST(Atlas, RandomPointsAwayFromBoundariesAgree) {
  // A point is answered by its cell's centre. Where the exact state is the same at the
  // centre and the 8 corners of the cell, the point is taken to be away from a shadow
  // boundary; there the atlas must agree with ExactShadow at the point itself.
  std::mt19937_64 rng(77);
  std::uniform_real_distribution<double> U(0, 1);
  const mapping::CityMesh mesh = random_scene(rng);
  const ExactShadow exact(mesh);
  AtlasData data;
  data.bundle_id = "random-points";
  AtlasGridOptions opt;
  opt.extent = Eigen::AlignedBox2d(Eigen::Vector2d(0, 0), Eigen::Vector2d(60, 60));
  opt.resolution_m = 0.5;
  opt.z0_m = 0;
  opt.top_m = 50;
  const std::vector<AtlasSlot> slots = {{UtcTime{0}, sun_dir(150, 25)}};
  data = build_atlas(mesh, "random-points", {}, mesh_box(mesh), slots, opt);
  const fs::path file = temp_dir() / "points.atlas";
  write_atlas(data, file);
  const Atlas atlas = Atlas::open(file);
  const AtlasGrid& g = atlas.grid();
  const Vector3d s = slots[0].sun_enu;
  std::size_t away = 0, agree = 0, n = 8000;
  for (std::size_t i = 0; i < n; ++i) {
    const Vector3d p(U(rng) * 60, U(rng) * 60, U(rng) * 50);
    const Vector3d cell =
        ((p - Vector3d(g.x_min_m, g.y_min_m, g.z0_m)) / g.resolution_m).array().floor().matrix();
    const Vector3d lo = Vector3d(g.x_min_m, g.y_min_m, g.z0_m) + cell * g.resolution_m;
    const bool centre = exact.shaded(lo + Vector3d::Constant(g.resolution_m / 2), s);
    bool uniform = true;
    for (int c = 0; c < 8 && uniform; ++c) {
      const Vector3d corner = lo + g.resolution_m * Vector3d(c & 1, (c >> 1) & 1, (c >> 2) & 1);
      uniform = exact.shaded(corner, s) == centre;
    }
    if (!uniform) continue;
    ++away;
    const Light l = atlas.lookup(p, 0);
    ASSERT_NE(l, Light::kUnknown);
    if ((l == Light::kShaded) == exact.shaded(p, s)) ++agree;
  }
  EXPECT_GT(away, n * 7 / 10);
  EXPECT_GE(static_cast<double>(agree), 0.999 * static_cast<double>(away));
}

TEST(Atlas, SunBelowHorizonShadesEveryCell) {
  mapping::CityMesh mesh;
  add_box(mesh, {0, 0, 0}, {5, 5, 5}, 0);
  AtlasGridOptions opt;
  opt.extent = Eigen::AlignedBox2d(Eigen::Vector2d(-10, -10), Eigen::Vector2d(20, 20));
  const AtlasGrid g = make_grid(mesh_box(mesh), opt);
  EXPECT_EQ(g.nz, 15u);  // default top: 5 m building + 10 m margin
  const ShadowRasterizer raster(mesh, g);
  for (const Vector3d& s : {sun_dir(10, -3), sun_dir(10, 0)}) {
    const SlotShadow slot = raster.compute(s);
    EXPECT_EQ(slot.shaded_cells(), std::uint64_t{g.columns()} * g.nz);
  }
}

TEST(Atlas, GridRejectsBadParameters) {
  const Eigen::AlignedBox3d box(Vector3d(0, 0, 0), Vector3d(10, 10, 10));
  AtlasGridOptions opt;
  opt.resolution_m = 0;
  EXPECT_THROW(make_grid(box, opt), RangeError);
  opt.resolution_m = 0.001;
  opt.top_m = 100;  // 100000 cells per column
  EXPECT_THROW(make_grid(box, opt), RangeError);
  opt = {};
  opt.extent = Eigen::AlignedBox2d(Eigen::Vector2d(5, 5), Eigen::Vector2d(5, 9));
  EXPECT_THROW(make_grid(box, opt), RangeError);
}

class AtlasFile : public ::testing::Test {
 protected:
  void SetUp() override {
    add_box(mesh_, {0, 0.25, 0}, {10, 10, 20}, 0);
    add_box(mesh_, {-40, 20, 0}, {10, 10, 30}, 1);  // outside the extent, west
    AtlasGridOptions opt;
    opt.extent = Eigen::AlignedBox2d(Eigen::Vector2d(-5, -5), Eigen::Vector2d(25, 40));
    opt.z0_m = 0;
    opt.top_m = 32;
    slots_ = {{UtcTime{0}, sun_dir(180, 45)},
              {UtcTime{900}, sun_dir(200, 35)},
              {UtcTime{1800}, sun_dir(260, 20)}};
    data_ = build_atlas(mesh_, "bundle-abc", {52.5, 13.4, 34}, mesh_box(mesh_), slots_, opt, 900);
    file_ = temp_dir() / "test.atlas";
    write_atlas(data_, file_);
  }
  void TearDown() override { fs::remove(file_); }

  std::vector<char> bytes() const {
    std::ifstream in(file_, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), {}};
  }
  void put(const std::vector<char>& b) const {
    std::ofstream out(file_, std::ios::binary | std::ios::trunc);
    out.write(b.data(), static_cast<std::streamsize>(b.size()));
  }
  /// Expects open() to throw InputError whose message names the file and contains `what`.
  void expect_refused(const std::string& what, const std::string& bundle = {}) const {
    try {
      (void)Atlas::open(file_, bundle);
      ADD_FAILURE() << "accepted a bad atlas (" << what << ")";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(file_.string()), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  }

  mapping::CityMesh mesh_;
  std::vector<AtlasSlot> slots_;
  AtlasData data_;
  fs::path file_;
};

TEST_F(AtlasFile, RoundTripKeepsEveryRange) {
  const Atlas a = Atlas::open(file_, "bundle-abc");
  EXPECT_EQ(a.bundle_id(), "bundle-abc");
  EXPECT_DOUBLE_EQ(a.origin().lat_deg, 52.5);
  EXPECT_DOUBLE_EQ(a.origin().lon_deg, 13.4);
  EXPECT_DOUBLE_EQ(a.step_s(), 900);
  EXPECT_DOUBLE_EQ(a.mesh_top_z_m(), 30);
  ASSERT_EQ(a.slot_count(), 3u);
  const AtlasGrid& g = a.grid();
  EXPECT_EQ(g.nx, data_.grid.nx);
  EXPECT_EQ(g.nz, 32u);
  const ExactShadow exact(mesh_);
  for (std::size_t s = 0; s < 3; ++s) {
    EXPECT_EQ(a.slot(s).time, slots_[s].time);
    EXPECT_EQ(a.slot(s).sun_enu, slots_[s].sun_enu);
    for (std::uint32_t iy = 0; iy < g.ny; ++iy)
      for (std::uint32_t ix = 0; ix < g.nx; ++ix) {
        std::vector<CellRange> buffer;
        const auto mine = a.column(s, ix, iy, buffer);
        const auto orig = data_.shadows[s].column(std::size_t{iy} * g.nx + ix);
        ASSERT_TRUE(std::equal(mine.begin(), mine.end(), orig.begin(), orig.end()));
        for (std::uint32_t k = 0; k < g.nz; k += 3) {
          const Vector3d c = g.cell_centre(ix, iy, k);
          ASSERT_EQ(a.lookup(c, s) == Light::kShaded, exact.shaded(c, slots_[s].sun_enu));
        }
      }
  }
  // The box to the west, outside the extent, shades the extent's west part in the low
  // western sun of slot 2: the ray from x = -4.5, y = 25.5, z = 0.5 meets its east wall (x = -30)
  // at y = 21.0, z = 9.9.
  EXPECT_EQ(a.lookup({-4.5, 25.5, 0.5}, 2), Light::kShaded);
}

TEST_F(AtlasFile, PointRules) {
  const Atlas a = Atlas::open(file_);
  EXPECT_EQ(a.lookup({-6, 0, 1}, 0), Light::kUnknown);    // west of the extent
  EXPECT_EQ(a.lookup({0, 41, 1}, 0), Light::kUnknown);    // north of it
  EXPECT_EQ(a.lookup({5, 20, -0.5}, 0), Light::kShaded);  // below the ground
  EXPECT_EQ(a.lookup({5, 20, 32.5}, 0), Light::kSunlit);  // above the top (32 m > 30 m)
  EXPECT_EQ(a.lookup({5, 20, std::nan("")}, 0), Light::kUnknown);
  EXPECT_EQ(a.lookup({5, 20, 0.5}, 0), Light::kShaded);  // behind the box
  EXPECT_EQ(a.lookup({5, -3, 0.5}, 0), Light::kSunlit);  // in front of it
}

TEST_F(AtlasFile, TimeRuleIsNearestSlotWithinHalfAStep) {
  const Atlas a = Atlas::open(file_);
  EXPECT_EQ(a.slot_for(UtcTime{449}), 0u);
  EXPECT_EQ(a.slot_for(UtcTime{450}), 0u);  // tie: the earlier slot
  EXPECT_EQ(a.slot_for(UtcTime{451}), 1u);
  EXPECT_EQ(a.slot_for(UtcTime{-450}), 0u);
  EXPECT_EQ(a.slot_for(UtcTime{2250}), 2u);
  EXPECT_FALSE(a.slot_for(UtcTime{2251}).has_value());
  EXPECT_FALSE(a.slot_for(UtcTime{-451}).has_value());
  // Outside the slots at 1970-01-01 01:00Z: Berlin (52.5 N, 13.4 E) at 02:00 local mean
  // time in January: the sun is far below the horizon, so everything is shaded.
  EXPECT_EQ(a.lookup({5, -3, 0.5}, UtcTime{3600}), Light::kShaded);
  EXPECT_EQ(a.lookup({5, -3, 0.5}, UtcTime{100}), Light::kSunlit);
}

TEST_F(AtlasFile, UnknownFallsBackToTheExactTest) {
  // 2024-06-21T11:06Z is close to solar noon at 13.4 E: sun about 61 deg high in the south.
  // A point 1 m north of the 30 m box (outside the extent) is shaded; 1 m south of it is lit.
  const Atlas a = Atlas::open(file_);
  const ExactShadow exact(mesh_);
  const UtcTime noon = parse_iso8601("2024-06-21T11:06:00Z");
  const SunPosition sun = sun_position(52.5, 13.4, 34, noon);
  ASSERT_GT(sun.direction_enu.z(), std::sin(deg_to_rad(55)));
  ASSERT_LT(sun.direction_enu.y(), 0);  // towards the south
  EXPECT_EQ(a.lookup({-35, 31, 1}, noon), Light::kUnknown);
  EXPECT_FALSE(a.sunlit({-35, 31, 1}, noon, exact));
  EXPECT_TRUE(a.sunlit({-35, 19, 1}, noon, exact));
}

TEST_F(AtlasFile, FlippedByteIsRefused) {
  auto b = bytes();
  b[b.size() / 2] ^= 0x10;
  put(b);
  expect_refused("checksum");
  b[b.size() / 2] ^= 0x10;
  b[20] ^= 0x01;  // inside the bundle id
  put(b);
  expect_refused("checksum");
}

TEST_F(AtlasFile, TruncatedFileIsRefused) {
  auto b = bytes();
  b.resize(b.size() - 100);
  put(b);
  expect_refused("truncated");
  b.resize(100);
  put(b);
  expect_refused("shorter than the header");
}

TEST_F(AtlasFile, WrongBundleIsRefused) { expect_refused("bundle", "another-bundle"); }

TEST_F(AtlasFile, BadMagicAndVersionAreRefused) {
  auto b = bytes();
  b[0] = 'X';
  put(b);
  expect_refused("bad magic");
  b[0] = 'H';
  b[8] = 9;  // version
  put(b);
  expect_refused("version");
}

TEST_F(AtlasFile, BadOffsetWithValidChecksumIsRefused) {
  // Structural validation does not rely on the checksums: corrupt one block offset of slot 0's
  // index, then re-sign the directory (CRC-32 over the header with its CRC field at byte 192
  // zeroed, the slot table and the indexes) and the whole file (SHA-256).
  auto b = bytes();
  const std::size_t slots = 3;
  const std::size_t blocks = std::size_t{(data_.grid.nx + 15) / 16} * ((data_.grid.ny + 15) / 16);
  const std::size_t index_at = 256 + 48 * slots;
  const std::size_t directory = index_at + slots * (blocks + 1) * 8;
  std::uint32_t v = 0xfffffff0u;
  std::memcpy(b.data() + index_at + 8 * 1, &v, 4);
  std::memset(b.data() + 192, 0, 4);
  const auto* bytes_u8 = reinterpret_cast<const Bytef*>(b.data());
  const auto crc = static_cast<std::uint32_t>(
      ::crc32(::crc32(0L, Z_NULL, 0), bytes_u8, static_cast<uInt>(directory)));
  std::memcpy(b.data() + 192, &crc, 4);
  unsigned char d[32];
  unsigned int len = 0;
  EVP_Digest(b.data(), b.size() - 32, d, &len, EVP_sha256(), nullptr);
  std::memcpy(b.data() + b.size() - 32, d, 32);
  put(b);
  expect_refused("block offset");
}

TEST_F(AtlasFile, DescribeListsSlots) {
  const nlohmann::json j = describe_atlas(file_);
  EXPECT_EQ(j.at("bundle_id"), "bundle-abc");
  EXPECT_EQ(j.at("resolution_m"), 1.0);
  EXPECT_EQ(j.at("slots").size(), 3u);
  EXPECT_EQ(j.at("slots")[1].at("time"), "1970-01-01T00:15:00Z");
  EXPECT_NEAR(j.at("slots")[0].at("elevation_deg").get<double>(), 45, 1e-9);
  EXPECT_NEAR(j.at("slots")[1].at("azimuth_deg").get<double>(), 200, 1e-9);
  EXPECT_EQ(j.at("extent").at("x_min"), -5.0);
}

TEST(AtlasBerlin, AgreesWithExactShadowOnTheKreuzbergTile) {
  const fs::path gml = fs::path(HELIO_ASSETS_DIR) / "cities/berlin/kreuzberg_3910_5817.gml";
  mapping::SourceModel model = mapping::read_city_file(gml, {});
  const mapping::GeoPoint origin = mapping::default_origin(model, model.crs);
  const mapping::Georeference geo(model.crs, origin);
  for (auto& b : model.buildings)
    for (auto& v : b.vertices) v = geo.to_local(v);
  const mapping::CityMesh mesh = mapping::merge_buildings(model.buildings);
  ASSERT_GT(mesh.triangles.size(), 5000u);
  const ExactShadow exact(mesh);
  AtlasGridOptions opt;
  opt.top_m = 60;
  const AtlasGrid g = make_grid(mesh_box(mesh), opt);
  const ShadowRasterizer raster(mesh, g);
  std::mt19937_64 rng(5817);
  std::uniform_int_distribution<std::uint32_t> X(0, g.nx - 1), Y(0, g.ny - 1), Z(0, g.nz - 1);
  for (const Vector3d& s : {sun_dir(135, 15), sun_dir(240, 40)}) {
    const SlotShadow slot = raster.compute(s);
    std::vector<Vector3d> pts;
    std::vector<std::pair<std::size_t, std::uint32_t>> cells;
    for (int i = 0; i < 12000; ++i) {
      const std::uint32_t ix = X(rng), iy = Y(rng), k = Z(rng) / 3;  // denser near the ground
      pts.push_back(g.cell_centre(ix, iy, k));
      cells.emplace_back(std::size_t{iy} * g.nx + ix, k);
    }
    const auto truth = exact.shaded_batch(pts, s);
    std::size_t bad = 0, shaded = 0;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      shaded += truth[i];
      if (slot.shaded(cells[i].first, cells[i].second) != (truth[i] == 1)) ++bad;
    }
    EXPECT_EQ(bad, 0u) << "sun " << s.transpose();
    EXPECT_GT(shaded, pts.size() / 20);
  }
}

}  // namespace
}  // namespace helio::shadow
