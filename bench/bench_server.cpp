// Server throughput over loopback: requests per second for single-point requests (one at a
// time and pipelined) and points per second in batches, against a trivial Environment so
// that the protocol and socket cost is what is measured.
#include "helio/server/client.hpp"
#include "helio/server/server.hpp"

#include <benchmark/benchmark.h>
#include <nlohmann/json.hpp>

#include <memory>

namespace {

class FlatEnv final : public helio::shadow::Environment {
 public:
  Eigen::AlignedBox3d bounds() const override {
    return {Eigen::Vector3d(-100, -100, 0), Eigen::Vector3d(100, 100, 100)};
  }
  helio::shadow::Occupancy occupancy(const Eigen::Vector3d& p) const override {
    return p.z() < 1 ? helio::shadow::Occupancy::occupied : helio::shadow::Occupancy::free;
  }
  double clearance(const Eigen::Vector3d& p) const override { return p.z(); }
  bool sunlit(const Eigen::Vector3d& p, helio::shadow::UtcTime) const override { return p.x() > 0; }
  double solar_power(const helio::shadow::Pose&, helio::shadow::UtcTime) const override {
    return 1;
  }
  helio::shadow::SunPosition sun(helio::shadow::UtcTime) const override { return {}; }
};

struct Fixture {
  Fixture() {
    helio::server::ServerOptions o;
    o.threads = 1;
    server = std::make_unique<helio::server::Server>(env, o);
    port = server->listen_tcp("127.0.0.1", 0);
    server->start();
  }
  FlatEnv env;
  std::unique_ptr<helio::server::Server> server;
  unsigned short port = 0;
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

void BM_OccupiedRoundTrip(benchmark::State& state) {
  helio::server::RemoteEnvironment remote("127.0.0.1:" + std::to_string(fixture().port));
  double z = 0;
  for (auto _ : state) benchmark::DoNotOptimize(remote.occupied({1, 2, z += 1e-3}));
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_OccupiedRoundTrip);

void BM_SunlitBatch(benchmark::State& state) {
  helio::server::RemoteEnvironment remote("127.0.0.1:" + std::to_string(fixture().port));
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < state.range(0); ++i) pts.emplace_back(i % 200 - 100, i % 97, 10);
  for (auto _ : state) benchmark::DoNotOptimize(remote.sunlit_batch(pts, {1.7e9}));
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_SunlitBatch)->Arg(1000)->Arg(100000);

}  // namespace

BENCHMARK_MAIN();
