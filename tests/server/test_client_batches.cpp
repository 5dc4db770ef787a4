// RemoteEnvironment's batch requests (written with std::to_chars, replies read directly):
// every coordinate reaches the server as the same double, bit for bit, and the answers equal
// the in-process Environment's, also for the awkward doubles (-0, subnormals, 17 significant
// digits, huge values) and across chunk boundaries.
#include "box_env.hpp"

#include "helio/server/client.hpp"
#include "helio/server/protocol.hpp"
#include "helio/server/server.hpp"
#include "helio/shadow/time.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <iterator>
#include <limits>
#include <mutex>
#include <random>
#include <utility>
#include <vector>

namespace helio::server {
namespace {

using test::BoxEnv;
using test::ForwardingBoxEnv;

/// BoxEnv that records every point occupied() is asked about (in arrival order).
class RecordingEnv final : public ForwardingBoxEnv {
 public:
  shadow::Occupancy occupancy(const Eigen::Vector3d& p) const override {
    std::lock_guard l(m_);
    seen_.push_back(p);
    return box_.occupancy(p);
  }

  std::vector<Eigen::Vector3d> take() const {
    std::lock_guard l(m_);
    return std::exchange(seen_, {});
  }

 private:
  mutable std::mutex m_;
  mutable std::vector<Eigen::Vector3d> seen_;
};

bool same_bits(double a, double b) {
  std::uint64_t x, y;
  std::memcpy(&x, &a, sizeof x);
  std::memcpy(&y, &b, sizeof y);
  return x == y;
}

/// Random points with all 53 mantissa bits in use, and the doubles text round trips get wrong.
std::vector<Eigen::Vector3d> awkward_points(std::size_t n) {
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> xy(-55, 55), z(-2, 62);
  const double specials[] = {-0.0,
                             0.0,
                             std::numeric_limits<double>::denorm_min(),
                             -std::numeric_limits<double>::denorm_min(),
                             std::numeric_limits<double>::min(),
                             0.1 + 0.2,
                             1.0 / 3.0,
                             9007199254740993.0,  // 2^53 + 1 rounds to 2^53
                             1e300,
                             -1.7976931348623157e308,
                             12.000000000000002,
                             4.35};
  std::vector<Eigen::Vector3d> pts;
  for (std::size_t i = 0; i < n; ++i) {
    Eigen::Vector3d p(xy(rng), xy(rng), z(rng));
    if (i % 5 == 0) p[static_cast<int>(i % 3)] = specials[(i / 5) % std::size(specials)];
    pts.push_back(p);
  }
  return pts;
}

void check_batches(const ServerOptions& options) {
  RecordingEnv env;
  ServerOptions o = options;
  o.threads = 2;
  Server server(env, o);
  const auto port = server.listen_tcp("127.0.0.1", 0);
  server.start();
  const RemoteEnvironment remote("127.0.0.1:" + std::to_string(port));
  const std::vector<Eigen::Vector3d> pts = awkward_points(1000);

  (void)env.take();
  const std::vector<bool> occ = remote.occupied_batch(pts);
  const std::vector<Eigen::Vector3d> seen = env.take();
  ASSERT_EQ(seen.size(), pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i)
    for (int k = 0; k < 3; ++k)
      ASSERT_TRUE(same_bits(seen[i][k], pts[i][k]))
          << "point " << i << "[" << k << "]: sent " << pts[i][k] << ", server read " << seen[i][k];

  const shadow::UtcTime noon = shadow::parse_iso8601("2024-06-21T11:00:00Z");
  const shadow::UtcTime odd{noon.unix_s + 0.123456789};  // sent as POSIX seconds
  const std::vector<bool> lit = remote.sunlit_batch(pts, noon);
  const std::vector<bool> lit_odd = remote.sunlit_batch(pts, odd);
  const std::vector<double> cl = remote.clearance_batch(pts);
  ASSERT_EQ(occ.size(), pts.size());
  ASSERT_EQ(lit.size(), pts.size());
  ASSERT_EQ(lit_odd.size(), pts.size());
  ASSERT_EQ(cl.size(), pts.size());
  std::size_t lit_count = 0, occupied_count = 0, inexact_clearances = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    EXPECT_EQ(occ[i], env.box().occupied(pts[i])) << i;
    EXPECT_EQ(lit[i], env.box().sunlit(pts[i], noon)) << i;
    EXPECT_EQ(lit_odd[i], env.box().sunlit(pts[i], odd)) << i;
    EXPECT_TRUE(same_bits(cl[i], env.box().clearance(pts[i]))) << i << ": " << cl[i];
    lit_count += lit[i];
    occupied_count += occ[i];
    inexact_clearances += cl[i] != std::round(cl[i]);
  }
  // Both answers occur, and most clearances are irrational distances (all 17 digits matter).
  EXPECT_GT(lit_count, 0u);
  EXPECT_LT(lit_count, pts.size());
  EXPECT_GT(occupied_count, 0u);
  EXPECT_LT(occupied_count, pts.size());
  EXPECT_GT(inexact_clearances, pts.size() / 2);
  // Empty batches send nothing and answer nothing.
  EXPECT_TRUE(remote.occupied_batch({}).empty());
  // A non-finite coordinate is refused by the server, and the connection goes on.
  std::vector<Eigen::Vector3d> bad = {{1, 2, 3}, {std::nan(""), 0, 5}};
  try {
    (void)remote.clearance_batch(bad);
    ADD_FAILURE() << "NaN accepted";
  } catch (const RemoteError& e) {
    EXPECT_EQ(e.code(), error_code::kInvalidParams);
  }
  EXPECT_EQ(remote.occupied_batch({{15, 15, 10}, {0, 0, 10}}), std::vector<bool>({true, false}));
}

TEST(RemoteBatches, OneRequestPerBatch) { check_batches(ServerOptions{}); }

/// BoxEnv that counts the server's calls of each batch form: the server answers a batch
/// request with one such call (solar_power: one per 64 poses), so calls count requests.
class BatchCountingEnv final : public ForwardingBoxEnv {
 public:
  std::vector<shadow::Occupancy> occupancy_batch(
      const std::vector<Eigen::Vector3d>& p) const override {
    ++occupancy_calls;
    return shadow::Environment::occupancy_batch(p);
  }
  std::vector<double> clearance_batch(const std::vector<Eigen::Vector3d>& p) const override {
    ++clearance_calls;
    return shadow::Environment::clearance_batch(p);
  }
  std::vector<bool> sunlit_batch(const std::vector<Eigen::Vector3d>& p,
                                 shadow::UtcTime t) const override {
    ++sunlit_calls;
    return shadow::Environment::sunlit_batch(p, t);
  }
  std::vector<double> solar_power_batch(const std::vector<shadow::Pose>& p,
                                        shadow::UtcTime t) const override {
    ++solar_calls;
    return shadow::Environment::solar_power_batch(p, t);
  }
  mutable std::atomic<int> occupancy_calls{0}, clearance_calls{0}, sunlit_calls{0}, solar_calls{0};
};

/// Requests each batch method of RemoteEnvironment sends for 1000 points / 60 poses, when the
/// server takes at most max_batch points per request; answers checked against BoxEnv.
void count_requests(std::size_t max_batch, int point_requests, int pose_requests) {
  BatchCountingEnv env;
  ServerOptions o;
  o.threads = 1;
  o.workers = 1;
  o.limits.max_batch_points = max_batch;
  Server server(env, o);
  const auto port = server.listen_tcp("127.0.0.1", 0);
  server.start();
  const RemoteEnvironment remote("127.0.0.1:" + std::to_string(port));
  const std::vector<Eigen::Vector3d> pts = awkward_points(1000);
  const shadow::UtcTime noon = shadow::parse_iso8601("2024-06-21T11:00:00Z");
  std::vector<shadow::Pose> poses(60);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    poses[i].position = Eigen::Vector3d(-40.0 + double(i), 5.0, 10.0 + double(i % 7));
    poses[i].heading_rad = 0.1 * double(i);
  }
  const auto occupancy = remote.occupancy_batch(pts);
  EXPECT_EQ(env.occupancy_calls.exchange(0), point_requests);
  const auto occupied = remote.occupied_batch(pts);  // from occupancy_batch
  EXPECT_EQ(env.occupancy_calls.exchange(0), point_requests);
  const auto clearance = remote.clearance_batch(pts);
  EXPECT_EQ(env.clearance_calls.load(), point_requests);
  const auto lit = remote.sunlit_batch(pts, noon);
  EXPECT_EQ(env.sunlit_calls.load(), point_requests);
  const auto power = remote.solar_power_batch(poses, noon);
  EXPECT_EQ(env.solar_calls.load(), pose_requests);
  ASSERT_EQ(occupancy.size(), pts.size());
  ASSERT_EQ(power.size(), poses.size());
  std::size_t unknown = 0, lit_power = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    EXPECT_EQ(occupancy[i], env.box().occupancy(pts[i])) << i;
    EXPECT_EQ(occupied[i], env.box().occupied(pts[i])) << i;
    EXPECT_EQ(clearance[i], env.box().clearance(pts[i])) << i;
    EXPECT_EQ(lit[i], env.box().sunlit(pts[i], noon)) << i;
    unknown += occupancy[i] == shadow::Occupancy::unknown;
  }
  for (std::size_t i = 0; i < poses.size(); ++i) {
    EXPECT_EQ(power[i], env.box().solar_power(poses[i], noon)) << i;
    lit_power += power[i] > 0;
  }
  EXPECT_GT(unknown, 0u);  // awkward_points reaches outside the box: the third state occurs
  EXPECT_GT(lit_power, 0u);
  server.stop();
  server.wait();
}

TEST(RemoteBatches, EveryBatchFormIsOneRequest) { count_requests(100000, 1, 1); }

TEST(RemoteBatches, EveryBatchFormSplitsOnlyAtTheServersLimit) {
  count_requests(97, 11, 1);  // 1000 points: 10 x 97 + 30; 60 poses fit one request
  count_requests(25, 40, 3);  // 1000 points: 40 x 25; 60 poses: 25 + 25 + 10
}

TEST(RemoteBatches, SplitByPointCount) {
  ServerOptions o;
  o.limits.max_batch_points = 97;  // 1000 points: 11 requests, the last one short
  check_batches(o);
}

TEST(RemoteBatches, SplitByRequestBytes) {
  ServerOptions o;
  o.limits.max_request_bytes = 3000;  // ~60 bytes a point: about 50 points a request
  check_batches(o);
}

}  // namespace
}  // namespace helio::server
