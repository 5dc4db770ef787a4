// LocalEnvironment over an in-memory bundle holding one box building: occupancy and clearance
// against the box itself (cells whose centre is in the box, the ground, the documented mapped
// volume; brute-force distances), sunlit against ExactShadow at the true (ERFA) sun and
// against an independent ray-box slab test, solar power against hand values.
#include "helio/shadow/local_environment.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/mapping/units.hpp"
#include "helio/shadow/exact_shadow.hpp"
#include "helio/shadow/sun.hpp"
#include "helio/shadow/time.hpp"

#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <random>

#include <unistd.h>

using namespace helio;
using namespace helio::shadow;

namespace {

const Eigen::AlignedBox3d kBox(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(20, 10, 30));

mapping::Building box_building(const Eigen::AlignedBox3d& b) {
  mapping::Building out;
  out.id = "box";
  for (int i = 0; i < 8; ++i)
    out.vertices.emplace_back(i & 1 ? b.max().x() : b.min().x(), i & 2 ? b.max().y() : b.min().y(),
                              i & 4 ? b.max().z() : b.min().z());
  // Outward-facing quads (corner bits: x=1, y=2, z=4), two triangles each.
  const int q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                       {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : q) {
    out.triangles.push_back({std::uint32_t(f[0]), std::uint32_t(f[1]), std::uint32_t(f[2])});
    out.triangles.push_back({std::uint32_t(f[0]), std::uint32_t(f[2]), std::uint32_t(f[3])});
  }
  return out;
}

std::shared_ptr<mapping::CityBundle> make_bundle() {
  auto b = std::make_shared<mapping::CityBundle>();
  b->buildings.push_back(box_building(kBox));
  b->mesh = mapping::merge_buildings(b->buildings);
  mapping::VoxelizeOptions vo;
  vo.resolution_m = 1.0;
  b->occupancy = std::make_shared<mapping::OccupancyMap>(mapping::voxelize(b->buildings, vo));
  b->metadata.origin = {52.5, 13.4, 35.0};  // Berlin
  b->metadata.bundle_id = "test-box";
  b->metadata.bbox = kBox;
  return b;
}

/// Independent truth: does the ray p + s d, s > 0, meet the closed box? (slab test)
bool ray_hits_box(const Eigen::Vector3d& p, const Eigen::Vector3d& d,
                  const Eigen::AlignedBox3d& b) {
  double lo = 0, hi = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (d[a] == 0) {
      if (p[a] < b.min()[a] || p[a] > b.max()[a]) return false;
      continue;
    }
    double t1 = (b.min()[a] - p[a]) / d[a], t2 = (b.max()[a] - p[a]) / d[a];
    if (t1 > t2) std::swap(t1, t2);
    lo = std::max(lo, t1);
    hi = std::min(hi, t2);
    if (lo > hi) return false;
  }
  return true;
}

// 2026-06-21T16:00+02:00: the sun is in the west-south-west, about 40 degrees high.
const UtcTime kAfternoon = parse_iso8601("2026-06-21T16:00+02:00");

}  // namespace

namespace {

// The box's faces lie on cell boundaries of the 1 m grid, so by the voxelisation rules
// (docs/import.md: a cell is occupied when its centre is inside a building or below the
// ground; a face on a cell boundary crosses no open cell) the occupied cells inside the
// mapped volume are exactly those whose centre is in kBox or below z = 0.
// The mapped volume, from the documented rule (the box plus 20 m around, one 32-cell block of
// ground, 50 m of air above, rounded outwards to 32-cell blocks):
// x [0 - 20, 20 + 20] -> [-32, 64), y [-20, 30] -> [-32, 32), z [-32, 30 + 50] -> [-32, 96).
const Eigen::AlignedBox3d kMapped(Eigen::Vector3d(-32, -32, -32), Eigen::Vector3d(64, 32, 96));

Eigen::Vector3d cell_centre(const Eigen::Vector3d& p) { return (p.array().floor() + 0.5).matrix(); }

/// Independent truth for LocalEnvironment::occupied.
bool reference_occupied(const Eigen::Vector3d& p) {
  if (!kMapped.contains(p)) return true;  // outside the map counts as blocked
  const Eigen::Vector3d c = cell_centre(p);
  return kBox.contains(c) || c.z() < 0;
}

/// Brute force: distance from the cell centre of p to the nearest occupied cell centre in
/// `region` (the box's cells and the ground's), capped at cap.
double reference_clearance(const Eigen::Vector3d& p, const Eigen::AlignedBox3d& region,
                           double cap) {
  const Eigen::Vector3d c = cell_centre(p);
  double best = cap;
  for (double x = region.min().x() + 0.5; x < region.max().x(); x += 1)
    for (double y = region.min().y() + 0.5; y < region.max().y(); y += 1)
      for (double z = region.min().z() + 0.5; z < region.max().z(); z += 1) {
        const Eigen::Vector3d q(x, y, z);
        if (!(kBox.contains(q) || z < 0)) continue;
        best = std::min(best, (q - c).norm());
      }
  return best;
}

}  // namespace

TEST(LocalEnvironment, OccupiedAgreesWithTheBoxTheGroundAndTheMappedVolume) {
  const auto bundle = make_bundle();
  const LocalEnvironment env(bundle);
  EXPECT_TRUE(env.bounds().isApprox(kMapped))
      << env.bounds().min().transpose() << " .. " << env.bounds().max().transpose();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> ux(-40, 72), uy(-40, 40), uz(-40, 104);
  int inside = 0;
  for (int i = 0; i < 20000; ++i) {
    const Eigen::Vector3d p(ux(rng), uy(rng), uz(rng));
    ASSERT_EQ(env.occupied(p), reference_occupied(p)) << p.transpose();
    inside += kBox.contains(p);
  }
  EXPECT_GT(inside, 50);  // the sample reaches into the building
  // Near the box: just inside each face is occupied, just outside is free.
  EXPECT_TRUE(env.occupied({0.01, 5, 15}));
  EXPECT_FALSE(env.occupied({-0.01, 5, 15}));
  EXPECT_TRUE(env.occupied({10, 5, 29.99}));
  EXPECT_FALSE(env.occupied({10, 5, 30.01}));
  EXPECT_TRUE(env.occupied({10, 5, 1000}));  // outside the mapped volume
}

// The three states come from the OctoMap tree's nodes: an occupied node, a free node, and a
// point inside the mapped box where the tree has no node (never observed) is unknown.
TEST(LocalEnvironment, OccupancyIsTheTreesNodeState) {
  auto tree = std::make_shared<octomap::OcTree>(1.0);
  tree->updateNode(octomap::point3d(0.5f, 0.5f, 0.5f), true);
  tree->updateNode(octomap::point3d(3.5f, 3.5f, 3.5f), false);
  auto bundle = std::make_shared<mapping::CityBundle>();
  bundle->occupancy = std::make_shared<mapping::OccupancyMap>(tree);
  bundle->metadata.origin = {52.5, 13.4, 35.0};
  LocalEnvironmentOptions o;
  o.fixed_sun_enu = Eigen::Vector3d(0, 0, 1);
  const LocalEnvironment env(bundle, o);
  ASSERT_TRUE(env.bounds().contains(Eigen::Vector3d(1.5, 2.5, 2.5)));  // the two cells' box
  EXPECT_EQ(env.occupancy({0.5, 0.5, 0.5}), Occupancy::occupied);
  EXPECT_EQ(env.occupancy({3.5, 3.5, 3.5}), Occupancy::free);
  EXPECT_EQ(env.occupancy({1.5, 2.5, 2.5}), Occupancy::unknown);  // inside, no node
  EXPECT_EQ(env.occupancy({9.5, 9.5, 9.5}), Occupancy::unknown);  // outside the box
  EXPECT_FALSE(env.occupied({3.5, 3.5, 3.5}));
  EXPECT_TRUE(env.occupied({1.5, 2.5, 2.5}));  // unknown is not free
  EXPECT_EQ(env.occupancy_batch({{0.5, 0.5, 0.5}, {3.5, 3.5, 3.5}, {1.5, 2.5, 2.5}}),
            std::vector<Occupancy>({Occupancy::occupied, Occupancy::free, Occupancy::unknown}));
}

TEST(LocalEnvironment, ClearanceEqualsBruteForceDistances) {
  const auto bundle = make_bundle();
  LocalEnvironmentOptions o;
  o.max_clearance_m = 10;
  const LocalEnvironment env(bundle, o);
  EXPECT_FALSE(env.clearance_ready());  // the map is built by the first query that needs it
  EXPECT_EQ(env.clearance({10, 5, 15}), 0.0);
  // 6.5 m west of the wall x = 0: the wall's outermost occupied cell is centred at x = 0.5
  // (the face lies on the cell boundary), 7 m away; the ground is 16 m away.
  EXPECT_NEAR(env.clearance({-6.5, 5.5, 15.5}), 7.0, 1e-6);
  EXPECT_TRUE(env.clearance_ready());
  // Random cell centres near the box, against the brute-force nearest occupied cell centre
  // (searched within cap + 1 m of the point's cell).
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> ix(-12, 31), iy(-12, 21), iz(0, 40);
  for (int i = 0; i < 150; ++i) {
    const Eigen::Vector3d p(ix(rng) + 0.5, iy(rng) + 0.5, iz(rng) + 0.5);
    const Eigen::AlignedBox3d region(p.array() - 11.5, p.array() + 11.5);
    EXPECT_NEAR(env.clearance(p), reference_clearance(p, region, o.max_clearance_m), 1e-4)
        << p.transpose();
  }
  // Far from everything except the ground, the cap applies.
  EXPECT_NEAR(env.clearance({kMapped.min().x() + 0.5, kMapped.min().y() + 0.5, 40.5}), 10.0, 1e-9);
}

TEST(LocalEnvironment, SunlitAgreesWithExactShadowAtTheTrueSun) {
  const auto bundle = make_bundle();
  LocalEnvironmentOptions o;
  o.shadow_mode = ShadowMode::exact;
  o.sun_window_start = UtcTime{kAfternoon.unix_s - 600};
  const LocalEnvironment env(bundle, o);
  const ExactShadow exact(bundle->mesh);
  std::mt19937 rng(3);
  // Around the box and the shadow it casts to the east-north-east.
  std::uniform_real_distribution<double> ux(-10, 60), uy(-15, 40), uz(0.1, 35), dt(0, 1800);
  int shaded = 0;
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 1500; ++i) {
    const Eigen::Vector3d p(ux(rng), uy(rng), uz(rng));
    if (kBox.contains(p)) continue;
    const UtcTime t{kAfternoon.unix_s + dt(rng)};
    const SunPosition sun = sun_position(52.5, 13.4, 35.0, t);  // the true sun, full ERFA
    const bool want = exact.sunlit(p, sun.direction_enu);
    ASSERT_EQ(env.sunlit(p, t), want) << p.transpose();
    ASSERT_EQ(want, !ray_hits_box(p, sun.direction_enu, kBox)) << p.transpose();
    shaded += want ? 0 : 1;
    pts.push_back(p);
  }
  EXPECT_GT(shaded, 50);  // the sample does cross the shadow (both answers occur)
  EXPECT_GT(int(pts.size()) - shaded, 50);
  // The batch form gives the same answers.
  const auto batch = env.sunlit_batch(pts, kAfternoon);
  const SunPosition sun = sun_position(52.5, 13.4, 35.0, kAfternoon);
  for (std::size_t i = 0; i < pts.size(); ++i)
    ASSERT_EQ(batch[i], !ray_hits_box(pts[i], sun.direction_enu, kBox));
  // The sun is in the west: east of the box, low down, is in its shadow.
  EXPECT_GT(sun.direction_enu.z(), 0);
  EXPECT_LT(sun.direction_enu.x(), 0);
  EXPECT_FALSE(env.sunlit({22, 5, 2}, kAfternoon));
  EXPECT_TRUE(env.sunlit({-2, 5, 2}, kAfternoon));
  // Night (00:30 local): nothing is sunlit.
  EXPECT_FALSE(env.sunlit({-2, 5, 40}, parse_iso8601("2026-06-21T00:30+02:00")));
}

TEST(LocalEnvironment, AtlasModeMatchesTheRayTestAtCellCentres) {
  const auto bundle = make_bundle();
  AtlasGridOptions go;
  go.extent = Eigen::AlignedBox2d(Eigen::Vector2d(-40, -30), Eigen::Vector2d(60, 40));
  go.resolution_m = 2.0;
  go.top_m = 40.0;
  go.z0_m = 0.0;
  const SunPosition s0 = sun_position(52.5, 13.4, 35.0, kAfternoon);
  const std::vector<AtlasSlot> slots = {{kAfternoon, s0.direction_enu}};
  const auto data =
      build_atlas(bundle->mesh, "test-box", bundle->metadata.origin, kBox, slots, go, 600);
  const auto file = std::filesystem::temp_directory_path() /
                    ("helio_test_local_env_" + std::to_string(::getpid()) + ".atlas");
  write_atlas(data, file);
  {
    LocalEnvironmentOptions o;
    o.sun_window_start = kAfternoon;
    const LocalEnvironment env(bundle, o, Atlas::open(file));
    ASSERT_TRUE(env.has_atlas());
    const auto& g = data.grid;
    int checked = 0;
    for (std::uint32_t iy = 0; iy < g.ny; iy += 3)
      for (std::uint32_t ix = 0; ix < g.nx; ix += 3)
        for (std::uint32_t k = 0; k < g.nz; k += 4) {
          const Eigen::Vector3d c = g.cell_centre(ix, iy, k);
          if (kBox.contains(c)) continue;
          // Atlas slot direction = sun at kAfternoon, so the truth is the ray test with it.
          ASSERT_EQ(env.sunlit(c, kAfternoon), !ray_hits_box(c, s0.direction_enu, kBox))
              << c.transpose();
          ++checked;
        }
    EXPECT_GT(checked, 100);
    // Outside the atlas extent the exact fallback answers.
    for (const Eigen::Vector3d& p :
         {Eigen::Vector3d(70, 5, 2), Eigen::Vector3d(22, -35, 1), Eigen::Vector3d(21, 5, 45)})
      EXPECT_EQ(env.sunlit(p, kAfternoon), !ray_hits_box(p, s0.direction_enu, kBox));
  }
  std::filesystem::remove(file);
  // An atlas of another bundle is refused.
  auto other = make_bundle();
  other->metadata.bundle_id = "another";
  write_atlas(data, file);
  EXPECT_THROW(LocalEnvironment(other, {}, Atlas::open(file)), InputError);
  std::filesystem::remove(file);
}

TEST(LocalEnvironment, SolarPowerHandValues) {
  const auto bundle = make_bundle();
  LocalEnvironmentOptions o;
  // Fixed sun from the south at 30 degrees elevation: s = (0, -cos 30, sin 30).
  o.fixed_sun_enu = Eigen::Vector3d(0, -std::cos(deg_to_rad(30)), std::sin(deg_to_rad(30)));
  const LocalEnvironment env(bundle, o);
  Pose level;
  level.position = {10, -30, 20};  // south of the box: sunlit
  // Level flight: panel normal (0, 0, 1), cos(theta) = sin 30 = 0.5;
  // P = eta S G cos(theta) = 0.2 * 0.3 m^2 * 380 W/m^2 * 0.5 = 11.4 W.
  EXPECT_NEAR(env.solar_power(level, kAfternoon), 11.4, 1e-9);
  // Banked 30 degrees right wing down while flying east (heading 90 deg): the normal tilts to
  // the south, n = (cos psi sin phi, -sin psi sin phi, cos phi) = (0, -0.5, 0.866), so
  // cos(theta) = 0.866 * 0.5 + 0.5 * 0.866 = 0.8660, P = 22.8 * 0.8660 = 19.745 W.
  Pose banked = level;
  banked.heading_rad = deg_to_rad(90);
  banked.bank_rad = deg_to_rad(30);
  EXPECT_NEAR(env.solar_power(banked, kAfternoon), 22.8 * std::sqrt(3.0) / 2, 1e-9);
  // North of the box, low: shaded, 0 W.
  Pose shaded = level;
  shaded.position = {10, 12, 5};
  EXPECT_FALSE(env.sunlit(shaded.position, kAfternoon));
  EXPECT_EQ(env.solar_power(shaded, kAfternoon), 0.0);

  // Meinel clear-sky model at the real sun, at night and by day.
  LocalEnvironmentOptions m;
  m.solar.irradiance_model = IrradianceModel::meinel;
  m.sun_window_start = UtcTime{kAfternoon.unix_s - 60};
  const LocalEnvironment env2(bundle, m);
  Pose high;
  high.position = {-30, -30, 45};
  // Independent of the environment's cached sun: the full ERFA chain at that instant.
  const SunPosition truth = sun_position(52.5, 13.4, 35.0, kAfternoon);
  ASSERT_TRUE(env2.sunlit(high.position, kAfternoon));
  // By hand: AM = 1 / (cos z + 0.50572 (96.07995 - z_deg)^-1.6364) (Kasten & Young 1989),
  // G = 1353 * 0.7^(AM^0.678) (Meinel & Meinel 1976), P = 0.2 * 0.3 * G * cos(theta), level
  // panel: cos(theta) = s_z. The cache's 1e-4 degree error moves P by far less than 1 mW.
  const double z = truth.apparent_zenith_rad, zd = rad_to_deg(z);
  const double am = 1 / (std::cos(z) + 0.50572 * std::pow(96.07995 - zd, -1.6364));
  const double g = 1353 * std::pow(0.7, std::pow(am, 0.678));
  EXPECT_NEAR(env2.solar_power(high, kAfternoon), 0.06 * g * truth.direction_enu.z(), 1e-3);
  EXPECT_EQ(env2.solar_power(high, parse_iso8601("2026-06-21T00:30+02:00")), 0.0);
  // The cached sun equals ERFA's within the cache's accuracy (1e-4 degrees).
  const SunPosition sun = env2.sun(kAfternoon);
  EXPECT_LT(std::acos(std::min(1.0, sun.direction_enu.dot(truth.direction_enu))), deg_to_rad(1e-4));
}

TEST(LocalEnvironment, RejectsBadOptions) {
  const auto bundle = make_bundle();
  LocalEnvironmentOptions o;
  o.max_clearance_m = -1;
  EXPECT_THROW(LocalEnvironment(bundle, o), RangeError);
  LocalEnvironmentOptions f;
  f.fixed_sun_enu = Eigen::Vector3d::Zero();
  EXPECT_THROW(LocalEnvironment(bundle, f), RangeError);
  EXPECT_THROW(LocalEnvironment(nullptr), InputError);
}
