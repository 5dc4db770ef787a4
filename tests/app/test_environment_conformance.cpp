// One conformance test for every Environment: LocalEnvironment over a crafted box city,
// RemoteEnvironment over a real TCP socket to a server over that same LocalEnvironment, and
// VoxelGridEnvironment over a MovingAI file holding the same box. Expectations are computed by
// hand from the box geometry (below), never taken from the code under test: the three
// occupancy states, clearance, shadows of a fixed sun; then batch forms equal to the single
// queries, and remote answers equal to local ones.
#include "helio/app/quick_map.hpp"
#include "helio/mapping/bundle.hpp"
#include "helio/mapping/city_model.hpp"
#include "helio/mapping/occupancy.hpp"
#include "helio/server/client.hpp"
#include "helio/server/server.hpp"
#include "helio/shadow/local_environment.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <unistd.h>

using namespace helio;
using shadow::Occupancy;

namespace {

// The building: the box [10, 20] x [10, 20] x [0, 30] m on flat ground z = 0.
constexpr double kLo = 10, kHi = 20, kTop = 30;
// The MovingAI grid: 1 m cells, 40 x 40 x 48 (top face 12.5 m above the highest test point).
constexpr int kNx = 40, kNy = 40, kNz = 48;
constexpr double kResolutionM = 1.0;
const shadow::UtcTime kTime{1718967600.0};  // 2024-06-21T11:00:00Z (the fixed sun ignores it)
constexpr double kNoCheck = std::numeric_limits<double>::quiet_NaN();

mapping::Building box_building() {
  mapping::Building b;
  b.id = "box";
  b.height_m = kTop;
  for (int i = 0; i < 8; ++i)
    b.vertices.emplace_back(i & 1 ? kHi : kLo, i & 2 ? kHi : kLo, i & 4 ? kTop : 0.0);
  // Outward-facing quads (corner bits: x=1, y=2, z=4), two triangles each.
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    b.triangles.push_back({std::uint32_t(q[0]), std::uint32_t(q[1]), std::uint32_t(q[2])});
    b.triangles.push_back({std::uint32_t(q[0]), std::uint32_t(q[2]), std::uint32_t(q[3])});
  }
  return b;
}

std::shared_ptr<const mapping::CityBundle> box_bundle() {
  auto c = std::make_shared<mapping::CityBundle>();
  c->buildings.push_back(box_building());
  c->mesh = mapping::merge_buildings(c->buildings);
  mapping::VoxelizeOptions vo;
  vo.resolution_m = kResolutionM;  // margin 20 m, 50 m of air above the roof
  c->occupancy = std::make_shared<mapping::OccupancyMap>(mapping::voxelize(c->buildings, vo));
  c->metadata.origin = {52.5, 13.4, 35.0};
  c->metadata.bundle_id = "conformance-box";
  return c;
}

/// The sun due east, 45 degrees up: a point west of the wall x = 10 at height z is shaded
/// when z + (10 - x) < 30 (the ray climbs 1 m per metre east) and its y lies in [10, 20].
const Eigen::Vector3d kSunEast = Eigen::Vector3d(1, 0, 1).normalized();

/// A test point with its hand-derived answers in one world.
struct Case {
  Eigen::Vector3d p;
  Occupancy occupancy;
  std::optional<bool> sunlit;  ///< None: not asserted (inside a building, outside the map).
  double clearance_m;          ///< kNoCheck: not asserted.
};

/// A world under test and what a hand computation says about it.
struct World {
  std::string name;
  const shadow::Environment* env;
  std::vector<Case> cases;
  double clearance_tolerance_m;  ///< Of clearance against clearance_m.
  bool has_sun_model;            ///< False: solar_power is 0 everywhere.
};

// Points on cell centres (so no answer depends on a cell boundary), named for the comments.
const Eigen::Vector3d kInside(15.5, 15.5, 10.5), kWest(5.5, 15.5, 10.5), kEast(25.5, 15.5, 10.5),
    kWestHigh(5.5, 15.5, 28.5), kAboveRoof(15.5, 15.5, 35.5), kFarAway(1e4, 1e4, 10.5),
    kWestOfGrid(-0.5, 15.5, 10.5);

/// Box city, fixed sun east. Clearance: the ClearanceMap measures between 1 m cells, so
/// within one cell of the distance to the box's surface.
std::vector<Case> city_cases() {
  return {{kInside, Occupancy::occupied, std::nullopt, 0.0},
          {kWest, Occupancy::free, false, 4.5},     // 10.5 + 4.5 = 15 < 30: wall in the way
          {kEast, Occupancy::free, true, 5.5},      // the sun is away from the box
          {kWestHigh, Occupancy::free, true, 4.5},  // 28.5 + 4.5 = 33 > 30: over the roof
          {kAboveRoof, Occupancy::free, true, 5.5},
          {kFarAway, Occupancy::unknown, std::nullopt, 0.0},  // outside the mapped volume
          {kWestOfGrid, Occupancy::free, false, kNoCheck}};   // 10.5 + 10.5 = 21 < 30
}

/// MovingAI grid: sunlit is "not occupied" (no sun model); clearance is the distance to the
/// nearest occupied cell centre or grid face, exactly.
std::vector<Case> grid_cases() {
  return {{kInside, Occupancy::occupied, false, 0.0},
          {kWest, Occupancy::free, true, 5.0},       // cell centre (10.5, 15.5, 10.5)
          {kEast, Occupancy::free, true, 6.0},       // (19.5, 15.5, 10.5)
          {kWestHigh, Occupancy::free, true, 5.0},   // (10.5, 15.5, 28.5)
          {kAboveRoof, Occupancy::free, true, 6.0},  // (15.5, 15.5, 29.5); top face 12.5 away
          {kFarAway, Occupancy::unknown, false, 0.0},
          {kWestOfGrid, Occupancy::unknown, false, 0.0}};  // x < 0: outside the grid
}

std::filesystem::path write_movingai_box() {
  const auto file = std::filesystem::temp_directory_path() /
                    ("helio-conformance-" + std::to_string(::getpid()) + ".3dmap");
  std::ofstream out(file);
  out << "voxel " << kNx << ' ' << kNy << ' ' << kNz << '\n';
  for (int x = int(kLo); x < int(kHi); ++x)
    for (int y = int(kLo); y < int(kHi); ++y)
      for (int z = 0; z < int(kTop); ++z) out << x << ' ' << y << ' ' << z << '\n';
  return file;
}

std::vector<shadow::Pose> poses_at(const std::vector<Eigen::Vector3d>& points) {
  std::vector<shadow::Pose> out;
  for (std::size_t i = 0; i < points.size(); ++i) {
    shadow::Pose pose;
    pose.position = points[i];
    pose.heading_rad = 0.3 * double(i);  // varied, so a pose mix-up changes the power
    pose.bank_rad = 0.05 * double(i);
    out.push_back(pose);
  }
  return out;
}

/// The three worlds, built once: the local environment, a server over it on 127.0.0.1 with a
/// client connected, and the MovingAI grid read from a real file.
struct Worlds {
  Worlds() {
    shadow::LocalEnvironmentOptions lo;
    lo.fixed_sun_enu = kSunEast;
    const auto bundle = box_bundle();
    local = std::make_unique<shadow::LocalEnvironment>(bundle, lo);
    server::ServerOptions so;
    so.threads = 1;
    so.workers = 1;
    so.limits.max_batch_points = 3;  // the 7-point batches go out in 3 requests
    server = std::make_unique<server::Server>(*local, so, std::nullopt,
                                              server::CityServices{bundle, {}});
    const std::uint16_t port = server->listen_tcp("127.0.0.1", 0);
    server->start();
    remote = std::make_unique<server::RemoteEnvironment>("127.0.0.1:" + std::to_string(port));
    const auto file = write_movingai_box();
    grid = app::read_movingai_voxels(file);
    std::filesystem::remove(file);
  }
  ~Worlds() {
    remote.reset();
    server->stop();
    server->wait();
  }
  std::vector<World> all() const {
    return {{"local", local.get(), city_cases(), kResolutionM, true},
            {"remote", remote.get(), city_cases(), kResolutionM, true},
            {"movingai", grid.get(), grid_cases(), 1e-12, false}};
  }
  std::unique_ptr<shadow::LocalEnvironment> local;
  std::unique_ptr<server::Server> server;
  std::unique_ptr<server::RemoteEnvironment> remote;
  std::shared_ptr<app::VoxelGridEnvironment> grid;
};

const Worlds& worlds() {
  static const Worlds w;
  return w;
}

/// The four numbers of a sun position are the same doubles.
void expect_same_sun(const shadow::SunPosition& a, const shadow::SunPosition& b) {
  EXPECT_EQ(a.azimuth_rad, b.azimuth_rad);
  EXPECT_EQ(a.zenith_rad, b.zenith_rad);
  EXPECT_EQ(a.apparent_zenith_rad, b.apparent_zenith_rad);
  EXPECT_EQ(a.direction_enu, b.direction_enu);
}

/// Times every `step_s` seconds from kTime.
std::vector<shadow::UtcTime> times_from_ktime(int n, double step_s) {
  std::vector<shadow::UtcTime> out;
  for (int i = 0; i < n; ++i) out.push_back(shadow::UtcTime{kTime.unix_s + step_s * i});
  return out;
}

std::vector<Eigen::Vector3d> points_of(const World& w) {
  std::vector<Eigen::Vector3d> out;
  for (const auto& c : w.cases) out.push_back(c.p);
  return out;
}

TEST(EnvironmentConformance, ThreeOccupancyStatesAndOccupiedFromThem) {
  for (const World& w : worlds().all()) {
    for (const Case& c : w.cases) {
      SCOPED_TRACE(w.name + " at " + std::to_string(c.p.x()) + ", " + std::to_string(c.p.y()) +
                   ", " + std::to_string(c.p.z()));
      EXPECT_EQ(w.env->occupancy(c.p), c.occupancy);
      // Unknown is not free: planners must treat it as an obstacle.
      EXPECT_EQ(w.env->occupied(c.p), c.occupancy != Occupancy::free);
      EXPECT_EQ(w.env->bounds().contains(c.p), c.occupancy != Occupancy::unknown);
    }
  }
}

TEST(EnvironmentConformance, ClearanceAndShadowsMatchTheHandValues) {
  for (const World& w : worlds().all()) {
    for (const Case& c : w.cases) {
      SCOPED_TRACE(w.name + " at " + std::to_string(c.p.x()) + ", " + std::to_string(c.p.y()) +
                   ", " + std::to_string(c.p.z()));
      if (!std::isnan(c.clearance_m)) {
        EXPECT_NEAR(w.env->clearance(c.p), c.clearance_m, w.clearance_tolerance_m);
      }
      if (c.sunlit) {
        EXPECT_EQ(w.env->sunlit(c.p, kTime), *c.sunlit);
      }
      shadow::Pose pose;
      pose.position = c.p;
      const double power = w.env->solar_power(pose, kTime);
      if (w.has_sun_model && c.sunlit) {
        if (*c.sunlit) {
          EXPECT_GT(power, 0.0);
        } else {
          EXPECT_EQ(power, 0.0);
        }
      }
      if (!w.has_sun_model) {
        EXPECT_EQ(power, 0.0);
      }
    }
  }
}

TEST(EnvironmentConformance, BatchFormsEqualTheSingleQueries) {
  for (const World& w : worlds().all()) {
    SCOPED_TRACE(w.name);
    const auto pts = points_of(w);
    const auto poses = poses_at(pts);
    const auto occupancy = w.env->occupancy_batch(pts);
    const auto occupied = w.env->occupied_batch(pts);
    const auto clearance = w.env->clearance_batch(pts);
    const auto sunlit = w.env->sunlit_batch(pts, kTime);
    const auto power = w.env->solar_power_batch(poses, kTime);
    const auto times = times_from_ktime(5, 3600.0);
    const auto suns = w.env->sun_batch(times);
    ASSERT_EQ(occupancy.size(), pts.size());
    ASSERT_EQ(occupied.size(), pts.size());
    ASSERT_EQ(clearance.size(), pts.size());
    ASSERT_EQ(sunlit.size(), pts.size());
    ASSERT_EQ(power.size(), pts.size());
    ASSERT_EQ(suns.size(), times.size());
    for (std::size_t i = 0; i < times.size(); ++i) expect_same_sun(suns[i], w.env->sun(times[i]));
    for (std::size_t i = 0; i < pts.size(); ++i) {
      SCOPED_TRACE(i);
      EXPECT_EQ(occupancy[i], w.env->occupancy(pts[i]));
      EXPECT_EQ(occupied[i], w.env->occupied(pts[i]));
      EXPECT_EQ(clearance[i], w.env->clearance(pts[i]));
      EXPECT_EQ(sunlit[i], w.env->sunlit(pts[i], kTime));
      EXPECT_EQ(power[i], w.env->solar_power(poses[i], kTime));
    }
    EXPECT_TRUE(w.env->occupancy_batch({}).empty());
    EXPECT_TRUE(w.env->solar_power_batch({}, kTime).empty());
    EXPECT_TRUE(w.env->sun_batch({}).empty());
  }
}

TEST(EnvironmentConformance, RemoteAnswersAsLocal) {
  const Worlds& w = worlds();
  const auto& local = *w.local;
  const auto& remote = *w.remote;
  EXPECT_EQ(remote.bounds().min(), local.bounds().min());
  EXPECT_EQ(remote.bounds().max(), local.bounds().max());
  const auto pts = points_of(w.all()[0]);
  const auto poses = poses_at(pts);
  EXPECT_EQ(remote.occupancy_batch(pts), local.occupancy_batch(pts));
  EXPECT_EQ(remote.clearance_batch(pts), local.clearance_batch(pts));
  EXPECT_EQ(remote.sunlit_batch(pts, kTime), local.sunlit_batch(pts, kTime));
  EXPECT_EQ(remote.solar_power_batch(poses, kTime), local.solar_power_batch(poses, kTime));
  for (std::size_t i = 0; i < pts.size(); ++i) {
    SCOPED_TRACE(i);
    EXPECT_EQ(remote.occupancy(pts[i]), local.occupancy(pts[i]));
    EXPECT_EQ(remote.clearance(pts[i]), local.clearance(pts[i]));
    EXPECT_EQ(remote.solar_power(poses[i], kTime), local.solar_power(poses[i], kTime));
  }
  expect_same_sun(remote.sun(kTime), local.sun(kTime));
}

// The worlds above fix the sun, so every time has the same answer. Here the ephemeris moves
// it: 600 times 10 minutes apart (pipelined by the client in several chunks of requests)
// must come back from the server in order, each equal to the in-process answer at its time.
TEST(EnvironmentConformance, SunBatchOverASocketFollowsTheEphemerisInOrder) {
  const auto bundle = box_bundle();
  const shadow::LocalEnvironment local(bundle, shadow::LocalEnvironmentOptions{});
  server::ServerOptions so;
  so.threads = 1;
  so.workers = 1;
  server::Server srv(local, so, std::nullopt, server::CityServices{bundle, {}});
  const std::uint16_t port = srv.listen_tcp("127.0.0.1", 0);
  srv.start();
  {
    const server::RemoteEnvironment remote("127.0.0.1:" + std::to_string(port));
    constexpr int kTimes = 600;
    constexpr double kStepS = 600.0;
    const auto times = times_from_ktime(kTimes, kStepS);
    const auto local_suns = local.sun_batch(times);
    const auto remote_suns = remote.sun_batch(times);
    ASSERT_EQ(local_suns.size(), times.size());
    ASSERT_EQ(remote_suns.size(), times.size());
    int distinct = 0;
    for (std::size_t i = 0; i < times.size(); ++i) {
      SCOPED_TRACE(i);
      expect_same_sun(local_suns[i], local.sun(times[i]));
      expect_same_sun(remote_suns[i], local_suns[i]);
      if (i > 0 && local_suns[i].azimuth_rad != local_suns[i - 1].azimuth_rad) ++distinct;
    }
    EXPECT_EQ(distinct, kTimes - 1);  // the sun moved between every two times
    // The connection is still in step: a single query after the batch gets its own answer.
    expect_same_sun(remote.sun(times[7]), local_suns[7]);
  }
  srv.stop();
  srv.wait();
}

}  // namespace
