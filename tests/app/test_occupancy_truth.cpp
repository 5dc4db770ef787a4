// The three occupancy states against OctoMap's own node lookup on real maps read from .bt
// files, never against OccupancyMap (the code under test):
//  - the Delft CityGML sample (assets/cities/small) imported through the library and written
//    as a bundle; its occupancy.bt is read a second time with octomap::OcTree::readBinary;
//  - a map OctoMap builds itself from a simulated scan (OcTree::insertPointCloud: free along
//    the rays, occupied at their ends), which has unobserved cells inside its box.
// Truth of a point p: OcTree::search(p) finds no node -> unknown; a node isNodeOccupied ->
// occupied; else free. Each map is opened the way the program opens it (open_world for the
// bundle, load_quick_map for a .bt) and asked in process and over a socket, one point at a time
// and in batches.
#include "helio/app/quick_map.hpp"
#include "helio/app/world.hpp"
#include "helio/mapping/bundle.hpp"
#include "helio/server/client.hpp"
#include "helio/server/server.hpp"
#include "helio/shadow/environment.hpp"

#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include <unistd.h>

#include <array>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

using namespace helio;
using shadow::Occupancy;
namespace fs = std::filesystem;

namespace {

constexpr double kImportResolutionM = 2.0;  // Delft import cell edge
constexpr double kScanResolutionM = 0.5;    // scan map cell edge
constexpr int kPoints = 4000;               // sample points per map
/// Sample box: the map's box grown by this fraction of its size on every side, so that
/// about half of the samples lie outside the mapped volume.
constexpr double kGrowFraction = 0.15;
/// Each state must be met at least this often among the samples, or the test proves little.
constexpr int kMinPerState = 100;

/// A fresh temporary directory, removed with the object.
struct TempDir {
  TempDir() {
    std::string tmpl = (fs::temp_directory_path() / "helio-occupancy-XXXXXX").string();
    if (!::mkdtemp(tmpl.data())) throw std::runtime_error("mkdtemp failed");
    path = tmpl;
  }
  ~TempDir() { fs::remove_all(path); }
  fs::path path;
};

/// OctoMap's answer, read from the .bt file by OctoMap alone.
class Truth {
 public:
  explicit Truth(const fs::path& bt) : tree_(0.1) {
    std::ifstream in(bt, std::ios::binary);
    if (!in || !tree_.readBinary(in)) throw std::runtime_error("cannot read " + bt.string());
    double x0, y0, z0, x1, y1, z1;
    tree_.getMetricMin(x0, y0, z0);
    tree_.getMetricMax(x1, y1, z1);
    box_ = Eigen::AlignedBox3d(Eigen::Vector3d(x0, y0, z0), Eigen::Vector3d(x1, y1, z1));
  }
  Occupancy at(const Eigen::Vector3d& p) const {
    const octomap::OcTreeNode* node = tree_.search(p.x(), p.y(), p.z());
    if (!node) return Occupancy::unknown;
    return tree_.isNodeOccupied(node) ? Occupancy::occupied : Occupancy::free;
  }
  /// The box of the tree's leaves (OctoMap's metric extent).
  const Eigen::AlignedBox3d& box() const { return box_; }

 private:
  octomap::OcTree tree_;
  Eigen::AlignedBox3d box_;
};

/// Seeded points over `box` grown by kGrowFraction on every side.
std::vector<Eigen::Vector3d> sample_points(const Eigen::AlignedBox3d& box, unsigned seed) {
  std::mt19937 rng(seed);
  const Eigen::Vector3d grow = kGrowFraction * box.sizes();
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < kPoints; ++i) {
    Eigen::Vector3d p;
    for (int k = 0; k < 3; ++k)
      p[k] = std::uniform_real_distribution<double>(box.min()[k] - grow[k],
                                                    box.max()[k] + grow[k])(rng);
    pts.push_back(p);
  }
  return pts;
}

/// Counts of the truth's states: inside the truth box, and outside it.
struct Counts {
  std::array<int, 3> inside{}, outside{};
};

/// Every answer of `env` (single and batch) equals the truth at every sample point, and
/// clearance is 0 wherever the truth is not free (unknown space has no clearance either);
/// returns the truth's counts.
Counts expect_matches_truth(const shadow::Environment& env, const Truth& truth,
                            const std::vector<Eigen::Vector3d>& pts) {
  Counts n;
  const std::vector<Occupancy> batch = env.occupancy_batch(pts);
  const std::vector<bool> occupied = env.occupied_batch(pts);
  const std::vector<double> clearance = env.clearance_batch(pts);
  EXPECT_EQ(batch.size(), pts.size());
  EXPECT_EQ(occupied.size(), pts.size());
  EXPECT_EQ(clearance.size(), pts.size());
  if (batch.size() != pts.size() || occupied.size() != pts.size() || clearance.size() != pts.size())
    return n;
  int mismatches = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const Occupancy want = truth.at(pts[i]);
    const bool in_box = truth.box().contains(pts[i]);
    ++(in_box ? n.inside : n.outside)[std::size_t(want)];
    const bool ok = env.occupancy(pts[i]) == want && batch[i] == want &&
                    occupied[i] == (want != Occupancy::free) &&
                    env.occupied(pts[i]) == (want != Occupancy::free) &&
                    (want == Occupancy::free || clearance[i] == 0.0);
    if (!ok && ++mismatches <= 5)
      ADD_FAILURE() << "point " << i << " (" << pts[i].transpose() << "): OctoMap says "
                    << shadow::to_string(want) << ", occupancy " << shadow::to_string(batch[i])
                    << " (batch), " << shadow::to_string(env.occupancy(pts[i]))
                    << " (single), clearance " << clearance[i] << " m";
  }
  EXPECT_EQ(mismatches, 0);
  return n;
}

/// A server over `env` on 127.0.0.1 and a client connected to it, for one test.
struct OverSocket {
  explicit OverSocket(const shadow::Environment& env) {
    server::ServerOptions so;
    so.threads = 1;
    so.workers = 1;
    server = std::make_unique<server::Server>(env, so, std::nullopt, server::CityServices{});
    const std::uint16_t port = server->listen_tcp("127.0.0.1", 0);
    server->start();
    remote = std::make_unique<server::RemoteEnvironment>("127.0.0.1:" + std::to_string(port));
  }
  ~OverSocket() {
    remote.reset();
    server->stop();
    server->wait();
  }
  std::unique_ptr<server::Server> server;
  std::unique_ptr<server::RemoteEnvironment> remote;
};

constexpr std::size_t kFree = std::size_t(Occupancy::free);
constexpr std::size_t kOccupied = std::size_t(Occupancy::occupied);
constexpr std::size_t kUnknown = std::size_t(Occupancy::unknown);

TEST(OccupancyTruth, ImportedCityBundleAnswersAsOctoMapsNodes) {
  mapping::ImportRequest req;
  req.sources = {fs::path(HELIO_ASSETS_DIR) / "cities" / "small" / "delft-citygml2.xml"};
  req.voxelize.resolution_m = kImportResolutionM;
  const TempDir dir;
  const fs::path bundle_dir = dir.path / "delft";
  mapping::write_bundle(mapping::import_city(req), bundle_dir);
  const Truth truth(bundle_dir / "occupancy.bt");

  app::WorldSource source;
  source.bundle = bundle_dir;
  const app::World world = app::open_world(source);
  const std::vector<Eigen::Vector3d> pts = sample_points(truth.box(), 7);
  const Counts local = expect_matches_truth(*world.env, truth, pts);
  // docs/import.md: inside the mapped box every cell is free or occupied, outside unknown.
  EXPECT_EQ(local.inside[kUnknown], 0);
  EXPECT_EQ(local.outside[kFree] + local.outside[kOccupied], 0);
  EXPECT_GE(local.inside[kFree], kMinPerState);
  EXPECT_GE(local.inside[kOccupied], kMinPerState);
  EXPECT_GE(local.outside[kUnknown], kMinPerState);

  const OverSocket socket(*world.env);
  expect_matches_truth(*socket.remote, truth, pts);
}

/// A scan of the wall x = kWallX, |y| <= kWallHalfM, 0 <= z <= kWallTopM from kSensor: rays
/// from the sensor end on the wall (occupied ends, free cells along them).
constexpr double kWallX = 20.0, kWallHalfM = 10.0, kWallTopM = 15.0, kScanStepM = 0.25;
const octomap::point3d kSensor(0.0f, 0.0f, 5.0f);

fs::path write_scan_map(const fs::path& dir) {
  octomap::OcTree tree(kScanResolutionM);
  octomap::Pointcloud cloud;
  for (double y = -kWallHalfM; y <= kWallHalfM; y += kScanStepM)
    for (double z = 0; z <= kWallTopM; z += kScanStepM)
      cloud.push_back(float(kWallX), float(y), float(z));
  tree.insertPointCloud(cloud, kSensor);
  const fs::path file = dir / "scan.bt";
  if (!tree.writeBinary(file.string())) throw std::runtime_error("cannot write " + file.string());
  return file;
}

TEST(OccupancyTruth, OctoMapScanAnswersAsItsNodesWithUnobservedCellsUnknown) {
  const TempDir dir;
  const fs::path bt = write_scan_map(dir.path);
  const Truth truth(bt);
  const app::QuickMap map = app::load_quick_map(bt);
  ASSERT_EQ(map.kind, "octomap");
  const std::vector<Eigen::Vector3d> pts = sample_points(truth.box(), 11);
  const Counts local = expect_matches_truth(*map.env, truth, pts);
  // The rays fan out from the sensor: the box's corners beside the sensor were never seen.
  EXPECT_GE(local.inside[kUnknown], kMinPerState);
  EXPECT_GE(local.inside[kFree], kMinPerState);
  EXPECT_GE(local.inside[kOccupied], kMinPerState / 10);  // a one-cell wall: fewer samples
  EXPECT_EQ(local.outside[kFree] + local.outside[kOccupied], 0);
  EXPECT_GE(local.outside[kUnknown], kMinPerState);

  const OverSocket socket(*map.env);
  expect_matches_truth(*socket.remote, truth, pts);
}

}  // namespace
