// `helio serve --http` as a subprocess over a small real city (two Berlin LoD2 files as 500 m
// tiles): the bundle's scene.glb (read back by assimp and by the GLB's own JSON chunk: one node
// per building, named and with extras as the bundle's building list, vertices where the bundle
// has them), the city's tiles (ids from the manifest, vertices where PROJ puts them through
// mapping::Georeference, the import's own conversion), an unknown tile, the port printed,
// SIGTERM ending with status 0; and `helio simulate`'s replay.json against its steps.csv,
// served at /api/replay.
#include "helio/mapping/bundle.hpp"
#include "helio/mapping/city.hpp"
#include "helio/mapping/georeference.hpp"
#include "support/cli.hpp"
#include "support/files.hpp"
#include "support/process.hpp"

#include <assimp/scene.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>
#include <assimp/Importer.hpp>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <unordered_set>
#include <vector>

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

using helio::test::HelioProcess;

/// The port of the "listening http 127.0.0.1:PORT" line `serve` prints (within 60 s), or -1.
int http_port(HelioProcess& serve) {
  const std::string prefix = "listening http 127.0.0.1:";
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < until) {
    const auto l = serve.line(1.0);
    if (l && l->rfind(prefix, 0) == 0) return std::stoi(l->substr(prefix.size()));
  }
  return -1;
}

/// The two Berlin files as a city of 500 m tiles at 4 m voxels, imported once.
class HttpServe : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = helio::test::make_temp_dir("helio_http_serve_");
    const fs::path berlin = fs::path(HELIO_ASSETS_DIR) / "cities" / "berlin";
    const auto run =
        helio::test::run_cli("import " + (berlin / "kreuzberg_3910_5817.gml").string() + " " +
                             (berlin / "tile_3900_5817.gml").string() +
                             " --tile-size 500 --resolution 4 --out " + (dir_ / "city").string());
    ASSERT_EQ(run.exit_code, 0) << run.output;
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  static fs::path city() { return dir_ / "city"; }
  /// The tile with the most buildings of its own.
  static const helio::mapping::CityTile& busiest(const helio::mapping::CityManifest& m) {
    const auto* best = &m.tiles.front();
    for (const auto& t : m.tiles)
      if (t.buildings > best->buildings) best = &t;
    return *best;
  }
  static fs::path dir_;
};
fs::path HttpServe::dir_;

/// The JSON chunk of a GLB (glTF 2.0, section 4.4: 12-byte header, then a JSON chunk).
json glb_json(const std::string& glb) {
  if (glb.size() < 20 || glb.compare(0, 4, "glTF") != 0) return nullptr;
  std::uint32_t length = 0, type = 0;
  std::memcpy(&length, glb.data() + 12, 4);
  std::memcpy(&type, glb.data() + 16, 4);
  if (type != 0x4E4F534Au || 20 + std::size_t(length) > glb.size()) return nullptr;
  return json::parse(glb.substr(20, length), nullptr, false);
}

/// Per named node of a GLB, its vertices in the file's axes (glTF y-up), read by assimp.
std::map<std::string, std::vector<Eigen::Vector3d>> glb_vertices(const std::string& glb) {
  Assimp::Importer importer;
  const aiScene* s = importer.ReadFileFromMemory(glb.data(), glb.size(), 0, "glb");
  EXPECT_NE(s, nullptr) << importer.GetErrorString();
  std::map<std::string, std::vector<Eigen::Vector3d>> out;
  if (!s) return out;
  for (unsigned i = 0; i < s->mRootNode->mNumChildren; ++i) {
    const aiNode* n = s->mRootNode->mChildren[i];
    auto& v = out[n->mName.C_Str()];
    for (unsigned m = 0; m < n->mNumMeshes; ++m) {
      const aiMesh* mesh = s->mMeshes[n->mMeshes[m]];
      for (unsigned k = 0; k < mesh->mNumVertices; ++k)
        v.emplace_back(mesh->mVertices[k].x, mesh->mVertices[k].y, mesh->mVertices[k].z);
    }
  }
  return out;
}

/// Largest distance from a point of `a` to the nearest point of `b`, metres.
double farthest_from(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b) {
  double worst = 0;
  for (const auto& p : a) {
    double best = std::numeric_limits<double>::infinity();
    for (const auto& q : b) best = std::min(best, (p - q).norm());
    worst = std::max(worst, best);
  }
  return worst;
}

httplib::Result get(int port, const std::string& path) {
  httplib::Client c("127.0.0.1", port);
  c.set_read_timeout(60, 0);
  return c.Get(path);
}

TEST_F(HttpServe, SceneGlbHasOneNodePerBuildingWithItsIdHeightAndVertices) {
  const auto manifest = helio::mapping::load_city_manifest(city());
  const fs::path bundle_dir = city() / busiest(manifest).file;
  HelioProcess serve({"serve", bundle_dir.string(), "--http", "0", "--no-warm"},
                     dir_ / "scene.err");
  const int port = http_port(serve);
  ASSERT_GT(port, 0) << serve.err();
  const auto res = get(port, "/api/scene.glb");
  ASSERT_TRUE(res);
  ASSERT_EQ(res->status, 200) << res->body.substr(0, 300);
  EXPECT_EQ(res->get_header_value("Content-Type"), "model/gltf-binary");

  // The truth: the bundle's building list as the mapping layer loads it.
  const auto bundle = helio::mapping::load_bundle_geometry(bundle_dir);
  std::map<std::string, const helio::mapping::Building*> expected;
  for (const auto& b : bundle.buildings)
    if (!b.triangles.empty()) expected[b.id] = &b;
  ASSERT_GT(expected.size(), 5u);

  const json gltf = glb_json(res->body);
  ASSERT_TRUE(gltf.is_object());
  std::set<std::string> names;
  for (const auto& n : gltf["nodes"]) {
    if (!n.contains("mesh")) continue;
    const std::string name = n["name"];
    EXPECT_TRUE(names.insert(name).second) << "two nodes named " << name;
    ASSERT_TRUE(expected.count(name)) << "node " << name << " is no building of the bundle";
    const helio::mapping::Building& b = *expected[name];
    EXPECT_EQ(n["extras"]["building_id"], name);
    double zmin = 1e9, zmax = -1e9;
    for (const auto& v : b.vertices) zmin = std::min(zmin, v.z()), zmax = std::max(zmax, v.z());
    const double height = std::isfinite(b.height_m) ? b.height_m : zmax - zmin;
    EXPECT_NEAR(n["extras"]["height_m"].get<double>(), height, 1e-9) << name;
    EXPECT_EQ(n["extras"]["height_source"], std::isfinite(b.height_m) ? "attribute" : "geometry");
    if (b.parent_id.empty()) {
      EXPECT_FALSE(n["extras"].contains("parent_id")) << name;
    } else {
      EXPECT_EQ(n["extras"]["parent_id"], b.parent_id) << name;
    }
  }
  EXPECT_EQ(names.size(), expected.size());

  // Vertices: glTF (x, y, z) is local ENU (x, -z, y) (y-up, as helio export writes).
  const auto vertices = glb_vertices(res->body);
  for (const auto& [name, b] : expected) {
    std::vector<Eigen::Vector3d> enu;
    for (const auto& v : vertices.at(name)) enu.emplace_back(v.x(), -v.z(), v.y());
    ASSERT_FALSE(enu.empty()) << name;
    EXPECT_LT(farthest_from(enu, b->vertices), 1e-3) << name;
  }
  EXPECT_EQ(get(port, "/api/tiles")->status, 404);  // a bundle has no tiles
  EXPECT_EQ(serve.terminate(), 0) << serve.err();
  // Beyond loopback only with a token.
  const auto open = helio::test::run_cli("serve " + bundle_dir.string() + " --http 0.0.0.0:0");
  EXPECT_NE(open.exit_code, 0);
  EXPECT_NE(open.err.find("not a loopback address"), std::string::npos) << open.err;
  // The default viewer directory is the build's, named in the help.
  const auto help = helio::test::run_cli("serve --help");
  EXPECT_NE(help.out.find("viewer/dist"), std::string::npos) << help.out;
}

TEST_F(HttpServe, CityTilesLineUpInTheCrsAboutTheReferenceOffset) {
  const auto manifest = helio::mapping::load_city_manifest(city());
  HelioProcess serve({"serve", city().string(), "--http", "127.0.0.1:0"}, dir_ / "city.err");
  const int port = http_port(serve);
  ASSERT_GT(port, 0) << serve.err();
  const auto list = get(port, "/api/tiles");
  ASSERT_TRUE(list);
  ASSERT_EQ(list->status, 200) << list->body;
  const json tiles = json::parse(list->body);
  EXPECT_EQ(tiles["crs"], manifest.crs);
  ASSERT_EQ(tiles["tiles"].size(), manifest.tiles.size());
  for (std::size_t i = 0; i < manifest.tiles.size(); ++i) {
    const auto& t = manifest.tiles[i];
    EXPECT_EQ(tiles["tiles"][i]["id"], t.id);
    EXPECT_EQ(tiles["tiles"][i]["min"][0].get<double>(), t.bounds.min().x());
    EXPECT_EQ(tiles["tiles"][i]["min"][1].get<double>(), t.bounds.min().y());
    EXPECT_EQ(tiles["tiles"][i]["max"][0].get<double>(), t.bounds.max().x());
    EXPECT_EQ(tiles["tiles"][i]["max"][1].get<double>(), t.bounds.max().y());
    EXPECT_EQ(tiles["tiles"][i]["buildings"], t.buildings);
    const auto meta = helio::mapping::load_bundle_metadata(city() / t.file);
    EXPECT_NEAR(tiles["tiles"][i]["min"][2].get<double>(), t.origin.h_m + meta.bbox.min().z(),
                1e-9);
    EXPECT_NEAR(tiles["tiles"][i]["max"][2].get<double>(), t.origin.h_m + meta.bbox.max().z(),
                1e-9);
  }
  const Eigen::Vector3d offset(tiles["reference_offset"][0], tiles["reference_offset"][1],
                               tiles["reference_offset"][2]);
  // The centre of the tiles' extent in whole metres, at the lowest tile origin.
  Eigen::AlignedBox2d extent;
  double lowest = 1e9;
  for (const auto& t : manifest.tiles)
    extent.extend(t.bounds), lowest = std::min(lowest, t.origin.h_m);
  EXPECT_EQ(offset, Eigen::Vector3d(std::round(extent.center().x()),
                                    std::round(extent.center().y()), std::round(lowest)));

  const auto& tile = busiest(manifest);
  const auto res = get(port, "/api/tiles/" + tile.id + ".glb");
  ASSERT_TRUE(res);
  ASSERT_EQ(res->status, 200) << res->body.substr(0, 300);
  // The truth: the tile's own buildings (not the copies of neighbours' reaching in), each
  // vertex taken to CRS by PROJ through the import's Georeference.
  const auto bundle = helio::mapping::load_bundle_geometry(city() / tile.file);
  const std::unordered_set<std::string> copies(bundle.metadata.neighbour_buildings.begin(),
                                               bundle.metadata.neighbour_buildings.end());
  std::map<std::string, const helio::mapping::Building*> own;
  for (const auto& b : bundle.buildings)
    if (!b.triangles.empty() && !copies.count(b.id)) own[b.id] = &b;
  const auto vertices = glb_vertices(res->body);
  std::set<std::string> names;
  for (const auto& [name, v] : vertices)
    if (!v.empty()) names.insert(name);
  std::set<std::string> own_names;
  for (const auto& [name, b] : own) own_names.insert(name);
  EXPECT_EQ(names, own_names);
  const helio::mapping::Georeference geo(manifest.crs, tile.origin);
  for (const auto& [name, b] : own) {
    std::vector<Eigen::Vector3d> local;
    for (const auto& v : vertices.at(name))
      local.push_back(geo.to_local(Eigen::Vector3d(v.x(), -v.z(), v.y()) + offset));
    EXPECT_LT(farthest_from(local, b->vertices), 0.01) << name;
  }

  const auto unknown = get(port, "/api/tiles/1_2.glb");
  ASSERT_TRUE(unknown);
  EXPECT_EQ(unknown->status, 404);
  EXPECT_NE(unknown->body.find("'1_2'"), std::string::npos) << unknown->body;
  EXPECT_EQ(get(port, "/api/scene.glb")->status, 404);  // a city has tiles instead
  EXPECT_EQ(serve.terminate(), 0) << serve.err();
}

/// Distance from p to the surface of a scenario obstacle (JSON, docs/avoidance.md) at t.
double obstacle_distance(const json& o, const Eigen::Vector3d& p, double t) {
  Eigen::Vector3d c(o["start"][0], o["start"][1], o["start"][2]);
  if (o.contains("velocity"))
    c += t * Eigen::Vector3d(o["velocity"][0], o["velocity"][1], o["velocity"][2]);
  if (o["shape"] == "sphere") return std::abs((p - c).norm() - o["radius_m"].get<double>());
  const Eigen::Vector3d h = 0.5 * Eigen::Vector3d(o["size_m"][0], o["size_m"][1], o["size_m"][2]);
  const Eigen::Vector3d d = (p - c).cwiseAbs() - h;
  const double outside = d.cwiseMax(0.0).norm();
  return outside > 0 ? outside : -d.maxCoeff();
}

/// The rows of a CSV file after its header, split at commas.
std::vector<std::vector<std::string>> csv_rows(const fs::path& file) {
  std::istringstream csv(helio::test::read_file(file));
  std::string line;
  std::getline(csv, line);  // header
  std::vector<std::vector<std::string>> rows;
  while (std::getline(csv, line)) {
    std::vector<std::string> cells;
    std::istringstream l(line);
    for (std::string c; std::getline(l, c, ',');) cells.push_back(c);
    rows.push_back(cells);
  }
  return rows;
}

/// Checks that every detection of the replay's steps is a return off the known map, so on an
/// unknown obstacle's surface (range noise 3 cm), none farther than the sensor's 60 m; returns
/// how many there are.
std::size_t detections_checked(const json& steps, const json& obstacles) {
  std::size_t detections = 0;
  for (const json& s : steps) {
    const Eigen::Vector3d p(s["position"][0], s["position"][1], s["position"][2]);
    for (const json& d : s["detections"]) {
      const Eigen::Vector3d q(d[0], d[1], d[2]);
      double nearest = std::numeric_limits<double>::infinity();
      for (const json& o : obstacles)
        nearest = std::min(nearest, obstacle_distance(o, q, s["t_s"]));
      EXPECT_LT(nearest, 0.25) << "detection at t " << s["t_s"] << " is on no obstacle";
      EXPECT_LT((q - p).norm(), 60.5);
      ++detections;
    }
  }
  return detections;
}

TEST_F(HttpServe, SimulateWritesAReplayThatAgreesWithItsStepsAndIsServed) {
  const fs::path scenario = fs::path(HELIO_ASSETS_DIR) / "scenarios" / "report_dynamic_urban.json";
  const fs::path out = dir_ / "sim";
  const auto run = helio::test::run_cli("simulate " + scenario.string() + " --out " + out.string());
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const json replay = json::parse(helio::test::read_file(out / "replay.json"));
  EXPECT_EQ(replay["mode"], "hybrid");
  EXPECT_EQ(replay["outcome"], "reached_goal");

  // steps.csv (written by the same run, read here as text) is the truth for every step.
  const auto rows = csv_rows(out / "steps.csv");
  const json& steps = replay["steps"];
  ASSERT_EQ(steps.size(), rows.size());
  ASSERT_GT(rows.size(), 100u);
  json switches = json::array();
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const json& s = steps[k];
    EXPECT_NEAR(s["t_s"].get<double>(), std::stod(rows[k][0]), 1e-9) << k;
    if (k > 0) {
      EXPECT_GT(s["t_s"].get<double>(), steps[k - 1]["t_s"].get<double>()) << k;
    }
    for (int a = 0; a < 3; ++a)
      EXPECT_NEAR(s["position"][a].get<double>(), std::stod(rows[k][1 + a]), 1.5e-3) << k;
    EXPECT_EQ(s["mode"], rows[k][7]) << k;
    EXPECT_NEAR(s["battery_j"].get<double>(), std::stod(rows[k][10]), 1.5e-3) << k;
    EXPECT_EQ(s["sunlit"].get<bool>(), rows[k][11] == "1") << k;
    if (k + 1 < rows.size()) {
      // heading_deg from true north eastward: the direction the vehicle moves next (the
      // vehicle turns at most 120 deg/s, 6 deg a step).
      const double dx = std::stod(rows[k + 1][1]) - std::stod(rows[k][1]);
      const double dy = std::stod(rows[k + 1][2]) - std::stod(rows[k][2]);
      const double moving = std::atan2(dx, dy) * 180.0 / M_PI;
      const double diff = std::remainder(s["heading_deg"].get<double>() - moving, 360.0);
      EXPECT_LT(std::abs(diff), 8.0) << "step " << k;
    }
    if (k > 0 && rows[k][7] != rows[k - 1][7])
      switches.push_back(
          {{"t_s", std::stod(rows[k][0])}, {"from", rows[k - 1][7]}, {"to", rows[k][7]}});
  }
  EXPECT_GE(switches.size(), 2u) << "the scenario avoids at least one obstacle";
  EXPECT_EQ(replay["mode_switches"], switches);

  const json sc = json::parse(helio::test::read_file(scenario));
  const json& obstacles = sc["avoidance"]["obstacles"];
  ASSERT_EQ(replay["obstacles"].size(), obstacles.size());
  EXPECT_GT(detections_checked(steps, obstacles), 50u);
  EXPECT_FALSE(replay["global_path"].empty());
  for (std::size_t i = 0; i < obstacles.size(); ++i) {
    EXPECT_EQ(replay["obstacles"][i]["id"], obstacles[i]["name"]);
    const json& track = replay["obstacles"][i]["track"];
    ASSERT_FALSE(track.empty());
    for (const json& point : track) {
      // The scenario's motion (start + t * velocity) is the truth of the centre.
      const json& o = obstacles[i];
      const double t = point["t_s"];
      for (int a = 0; a < 3; ++a) {
        const double v = o.contains("velocity") ? o["velocity"][a].get<double>() : 0.0;
        EXPECT_NEAR(point["position"][a].get<double>(), o["start"][a].get<double>() + t * v, 2e-3);
      }
    }
  }

  // Served as it is on disk; a directory without a replay is refused at start.
  const auto manifest = helio::mapping::load_city_manifest(city());
  const std::string bundle = (city() / busiest(manifest).file).string();
  HelioProcess serve({"serve", bundle, "--http", "0", "--no-warm", "--replay", out.string()},
                     dir_ / "replay.err");
  const int port = http_port(serve);
  ASSERT_GT(port, 0) << serve.err();
  const auto res = get(port, "/api/replay");
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 200);
  EXPECT_EQ(json::parse(res->body), replay);
  EXPECT_EQ(serve.terminate(), 0) << serve.err();
  const auto refused = helio::test::run_cli("serve " + bundle + " --http 0 --replay " +
                                            (dir_ / "no_such_sim").string());
  EXPECT_NE(refused.exit_code, 0);
  EXPECT_NE(refused.err.find("no_such_sim"), std::string::npos) << refused.err;
}

}  // namespace
