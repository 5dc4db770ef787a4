// glTF with georeference and 3D Tiles 1.1 (docs/gis.md), as `helio export` and `helio
// shadow-volumes` write them for the real Berlin-Kreuzberg tile and a city of two real Berlin
// files. The truth: PROJ's geocentric (ECEF) coordinates of the frame origin and of vertices,
// computed here; the ellipsoid normal and east direction at the origin (textbook formulas);
// the GLB container rules of glTF 2.0 section 4.4 and the accessor bounds of section 3.6,
// checked byte by byte; assimp's importer; and the bundle's own building ids read with the
// mapping library. CesiumJS is not available to the tests: this structure test is the check
// that a 3D Tiles client can load the tileset.
#include "helio/mapping/bundle.hpp"
#include "support/cli.hpp"
#include "support/files.hpp"

#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <proj.h>
#include <assimp/Importer.hpp>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
using helio::test::CliRun;
using helio::test::run_cli;
using nlohmann::json;

const fs::path kBerlin = fs::path(HELIO_ASSETS_DIR) / "cities" / "berlin";
constexpr double kPi = 3.14159265358979323846;

std::string q(const fs::path& p) {
  std::string s = "'";
  s += p.string();
  s += '\'';
  return s;
}

/// ECEF of a point of the topocentric frame about `o` (PROJ; local = 0: the origin itself).
Eigen::Vector3d proj_ecef(const helio::mapping::GeoPoint& o, const Eigen::Vector3d& local) {
  PJ_CONTEXT* ctx = proj_context_create();
  std::ostringstream def;
  def.precision(17);
  def << "+proj=pipeline +step +proj=unitconvert +xy_in=deg +xy_out=rad +step +proj=cart "
         "+ellps=WGS84";
  PJ* cart = proj_create(ctx, def.str().c_str());
  const PJ_COORD c = proj_trans(cart, PJ_FWD, proj_coord(o.lon_deg, o.lat_deg, o.h_m, 0));
  proj_destroy(cart);
  Eigen::Vector3d out(c.v[0], c.v[1], c.v[2]);
  if (local.norm() > 0) {
    std::ostringstream topo;
    topo.precision(17);
    topo << "+proj=topocentric +ellps=WGS84 +lat_0=" << o.lat_deg << " +lon_0=" << o.lon_deg
         << " +h_0=" << o.h_m;
    PJ* t = proj_create(ctx, topo.str().c_str());
    const PJ_COORD r = proj_trans(t, PJ_INV, proj_coord(local.x(), local.y(), local.z(), 0));
    proj_destroy(t);
    out = {r.v[0], r.v[1], r.v[2]};
  }
  proj_context_destroy(ctx);
  return out;
}

Eigen::Matrix4d column_major(const json& m) {
  EXPECT_EQ(m.size(), 16u);
  Eigen::Matrix4d out;
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) out(r, c) = m.at(std::size_t(4 * c + r)).get<double>();
  return out;
}

/// A rigid transform ENU -> ECEF at `o`: orthonormal, right-handed, last row (0 0 0 1), the
/// origin at PROJ's ECEF of o, up along the ellipsoid normal and east along the parallel.
void expect_enu_to_ecef(const Eigen::Matrix4d& m, const helio::mapping::GeoPoint& o) {
  const Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
  EXPECT_LT((r.transpose() * r - Eigen::Matrix3d::Identity()).norm(), 1e-9);
  EXPECT_NEAR(r.determinant(), 1.0, 1e-9);
  EXPECT_EQ(m.row(3), Eigen::RowVector4d(0, 0, 0, 1));
  EXPECT_LT((m.col(3).head<3>() - proj_ecef(o, Eigen::Vector3d::Zero())).norm(), 1e-3);
  const double lat = o.lat_deg * kPi / 180, lon = o.lon_deg * kPi / 180;
  const Eigen::Vector3d up(std::cos(lat) * std::cos(lon), std::cos(lat) * std::sin(lon),
                           std::sin(lat));
  const Eigen::Vector3d east(-std::sin(lon), std::cos(lon), 0);
  EXPECT_LT((r.col(2) - up).norm(), 1e-9);
  EXPECT_LT((r.col(0) - east).norm(), 1e-9);
}

helio::mapping::GeoPoint origin_of(const json& g) {
  return {g.at("lat_deg").get<double>(), g.at("lon_deg").get<double>(), g.at("h_m").get<double>()};
}

/// A GLB checked against glTF 2.0 section 4.4 (header, chunk types, lengths, padding) and
/// section 3.6 (every accessor within its buffer view, every view within the buffer).
struct Glb {
  json gltf;
  std::string bin;
};

std::uint32_t u32(const std::string& b, std::size_t at) {
  std::uint32_t v = 0;
  std::memcpy(&v, b.data() + at, 4);
  return v;
}

Glb parse_glb(const fs::path& file) {
  const std::string b = helio::test::read_file(file);
  Glb g;
  EXPECT_GE(b.size(), 20u);
  if (b.size() < 20) return g;
  EXPECT_EQ(b.substr(0, 4), "glTF");
  EXPECT_EQ(u32(b, 4), 2u);
  EXPECT_EQ(u32(b, 8), b.size());
  const std::uint32_t json_len = u32(b, 12);
  EXPECT_EQ(u32(b, 16), 0x4E4F534Au);  // JSON
  EXPECT_EQ(json_len % 4, 0u);
  EXPECT_LE(20 + std::size_t{json_len}, b.size());
  g.gltf = json::parse(b.substr(20, json_len));
  const std::size_t at = 20 + std::size_t{json_len};
  if (at < b.size()) {
    const std::uint32_t bin_len = u32(b, at);
    EXPECT_EQ(u32(b, at + 4), 0x004E4942u);  // BIN
    EXPECT_EQ(at + 8 + bin_len, b.size());
    g.bin = b.substr(at + 8, bin_len);
  }
  EXPECT_EQ(g.gltf["asset"]["version"], "2.0");
  const std::size_t buffer =
      g.gltf.contains("buffers") ? g.gltf["buffers"][0]["byteLength"].get<std::size_t>() : 0;
  EXPECT_LE(buffer, g.bin.size());
  for (const auto& v : g.gltf.value("bufferViews", json::array()))
    EXPECT_LE(v.value("byteOffset", 0u) + v["byteLength"].get<std::size_t>(), buffer);
  const std::map<int, std::size_t> component = {{5120, 1}, {5121, 1}, {5122, 2},
                                                {5123, 2}, {5125, 4}, {5126, 4}};
  const std::map<std::string, std::size_t> width = {
      {"SCALAR", 1}, {"VEC2", 2}, {"VEC3", 3}, {"VEC4", 4}, {"MAT4", 16}};
  for (const auto& a : g.gltf.value("accessors", json::array())) {
    const auto& view = g.gltf["bufferViews"][a["bufferView"].get<std::size_t>()];
    const std::size_t size =
        component.at(a["componentType"].get<int>()) * width.at(a["type"].get<std::string>());
    const std::size_t stride = view.value("byteStride", size);
    const std::size_t count = a["count"].get<std::size_t>();
    if (count > 0) {
      EXPECT_LE(a.value("byteOffset", 0u) + (count - 1) * stride + size,
                view["byteLength"].get<std::size_t>());
    }
  }
  return g;
}

/// Accessor `i` as doubles (float, uint32 components).
std::vector<double> accessor(const Glb& g, std::size_t i) {
  const auto& a = g.gltf["accessors"][i];
  const auto& view = g.gltf["bufferViews"][a["bufferView"].get<std::size_t>()];
  const std::size_t n = a["count"].get<std::size_t>() * (a["type"] == "VEC3" ? 3 : 1);
  const std::size_t off = view.value("byteOffset", 0u) + a.value("byteOffset", 0u);
  std::vector<double> out(n);
  for (std::size_t k = 0; k < n; ++k) {
    if (a["componentType"] == 5126) {
      float f = 0;
      std::memcpy(&f, g.bin.data() + off + 4 * k, 4);
      out[k] = f;
    } else {
      out[k] = u32(g.bin, off + 4 * k);
    }
  }
  return out;
}

/// The strings of a STRING property of the property table.
std::vector<std::string> strings(const Glb& g, const json& prop, std::size_t count) {
  const auto& views = g.gltf["bufferViews"];
  const auto& values = views[prop["values"].get<std::size_t>()];
  const auto& offsets = views[prop["stringOffsets"].get<std::size_t>()];
  EXPECT_EQ(offsets["byteLength"].get<std::size_t>(), 4 * (count + 1));
  const std::size_t v0 = values.value("byteOffset", 0u), o0 = offsets.value("byteOffset", 0u);
  std::vector<std::string> out;
  for (std::size_t i = 0; i < count; ++i) {
    const auto a = u32(g.bin, o0 + 4 * i), b = u32(g.bin, o0 + 4 * i + 4);
    EXPECT_LE(a, b);
    EXPECT_LE(b, values["byteLength"].get<std::size_t>());
    out.push_back(g.bin.substr(v0 + a, b - a));
  }
  return out;
}

/// A tile content: GLB structure, assimp import, feature ids on every vertex within the
/// property table, heights per feature equal to the vertices' extent. Its building ids.
std::vector<std::string> check_content(const fs::path& file, const helio::mapping::GeoPoint& o) {
  const Glb g = parse_glb(file);
  const auto used = g.gltf["extensionsUsed"].get<std::set<std::string>>();
  EXPECT_TRUE(used.count("EXT_mesh_features") && used.count("EXT_structural_metadata"));
  EXPECT_EQ(origin_of(g.gltf["asset"]["extras"]["georeference"]["origin"]).lat_deg, o.lat_deg);
  const auto& prim = g.gltf["meshes"][0]["primitives"][0];
  const auto& fids = prim["extensions"]["EXT_mesh_features"]["featureIds"][0];
  const auto& table = g.gltf["extensions"]["EXT_structural_metadata"]["propertyTables"]
                            [fids["propertyTable"].get<std::size_t>()];
  const std::size_t count = table["count"].get<std::size_t>();
  EXPECT_EQ(fids["featureCount"].get<std::size_t>(), count);
  EXPECT_EQ(fids["attribute"], 0);
  const auto pos = accessor(g, prim["attributes"]["POSITION"].get<std::size_t>());
  const auto fid = accessor(g, prim["attributes"]["_FEATURE_ID_0"].get<std::size_t>());
  const auto idx = accessor(g, prim["indices"].get<std::size_t>());
  EXPECT_EQ(pos.size(), 3 * fid.size());  // a feature id on every vertex
  std::vector<double> lo(count, INFINITY), hi(count, -INFINITY);
  for (std::size_t v = 0; v < fid.size(); ++v) {
    EXPECT_EQ(fid[v], std::floor(fid[v]));
    EXPECT_LT(fid[v], double(count));
    const auto f = std::size_t(fid[v]);
    lo[f] = std::min(lo[f], pos[3 * v + 1]), hi[f] = std::max(hi[f], pos[3 * v + 1]);  // y up
  }
  for (const double i : idx) EXPECT_LT(i, double(fid.size()));
  // height_m of each row is its own vertices' extent: the table and the ids belong together.
  const auto& hview =
      g.gltf["bufferViews"][table["properties"]["height_m"]["values"].get<std::size_t>()];
  for (std::size_t f = 0; f < count; ++f) {
    if (!std::isfinite(lo[f])) continue;
    double h = 0;
    std::memcpy(&h, g.bin.data() + hview.value("byteOffset", 0u) + 8 * f, 8);
    EXPECT_NEAR(h, hi[f] - lo[f], 1e-3) << file << " feature " << f;
  }
  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFile(file.string(), aiProcess_Triangulate);
  EXPECT_NE(scene, nullptr) << importer.GetErrorString();
  if (scene) {
    EXPECT_GT(scene->mNumMeshes, 0u);
  }
  return strings(g, table["properties"]["building_id"], count);
}

class GisTiles : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = std::make_unique<helio::test::TempDir>("helio_gis_tiles_");
    const CliRun b = run_cli("import " + q(kBerlin / "kreuzberg_3910_5817.gml") +
                             " --resolution 8 --out " + q(path("berlin")));
    ASSERT_EQ(b.exit_code, 0) << b.output;
  }
  static void TearDownTestSuite() { dir_.reset(); }
  static fs::path path(const std::string& name) { return dir_->path() / name; }
  static std::unique_ptr<helio::test::TempDir> dir_;
};
std::unique_ptr<helio::test::TempDir> GisTiles::dir_;

TEST_F(GisTiles, ExportedAndShadowVolumeGlbCarryTheGeoreferencePROJGives) {
  const auto bundle = helio::mapping::load_bundle_geometry(path("berlin"));
  const auto& o = bundle.metadata.origin;
  ASSERT_EQ(run_cli("export " + q(path("berlin")) + " --out " + q(path("b.glb"))).exit_code, 0);
  const Glb g = parse_glb(path("b.glb"));
  const json& geo = g.gltf["asset"]["extras"]["georeference"];
  EXPECT_EQ(geo["crs"], bundle.metadata.crs);
  EXPECT_EQ(origin_of(geo["origin"]).lat_deg, o.lat_deg);
  EXPECT_EQ(origin_of(geo["origin"]).lon_deg, o.lon_deg);
  EXPECT_EQ(origin_of(geo["origin"]).h_m, o.h_m);
  const Eigen::Matrix4d m = column_major(geo["enu_to_ecef"]);
  expect_enu_to_ecef(m, o);
  // Vertices of the first building: glTF (x, y, z) is ENU (x, -z, y); M puts it where PROJ does.
  const std::size_t pos = g.gltf["meshes"][0]["primitives"][0]["attributes"]["POSITION"];
  const auto p = accessor(g, pos);
  for (std::size_t v = 0; v + 2 < p.size() && v < 30; v += 3) {
    const Eigen::Vector3d enu(p[v], -p[v + 2], p[v + 1]);
    const Eigen::Vector3d ecef = (m * enu.homogeneous()).head<3>();
    EXPECT_LT((ecef - proj_ecef(o, enu)).norm(), 1e-3);
  }

  const std::string id = bundle.buildings.front().id;
  const CliRun sv = run_cli("shadow-volumes " + q(path("berlin")) +
                            " --time 2026-06-21T16:00:00+02:00 --quiet --buildings '" + id +
                            "' --out " + q(path("sv.glb")));
  ASSERT_EQ(sv.exit_code, 0) << sv.output;
  const Glb s = parse_glb(path("sv.glb"));
  expect_enu_to_ecef(column_major(s.gltf["asset"]["extras"]["georeference"]["enu_to_ecef"]), o);
  EXPECT_EQ(s.gltf["asset"]["extras"]["georeference"]["crs"], bundle.metadata.crs);
}

/// tileset.json: 3D Tiles 1.1 fields, errors decreasing to the leaves, a rigid root transform
/// at PROJ's ECEF of the origin, children boxes inside the root's; the contents' building ids.
std::vector<std::string> check_tileset(const fs::path& dir, std::size_t* children) {
  const json t = json::parse(helio::test::read_file(dir / "tileset.json"));
  EXPECT_EQ(t["asset"]["version"], "1.1");
  const double top = t["geometricError"].get<double>();
  const json& root = t["root"];
  const double root_error = root["geometricError"].get<double>();
  EXPECT_GE(top, 0);
  EXPECT_GE(root_error, 0);
  EXPECT_LE(root_error, top);
  EXPECT_TRUE(root["refine"] == "ADD" || root["refine"] == "REPLACE");
  const auto o = origin_of(t["extras"]["origin"]);
  expect_enu_to_ecef(column_major(root["transform"]), o);
  const auto box = root["boundingVolume"]["box"];
  EXPECT_EQ(box.size(), 12u);
  std::vector<std::string> ids;
  *children = root["children"].size();
  for (const auto& c : root["children"]) {
    EXPECT_LT(c["geometricError"].get<double>(), root_error);
    EXPECT_GE(c["geometricError"].get<double>(), 0);
    const auto cb = c["boundingVolume"]["box"];
    EXPECT_EQ(cb.size(), 12u);
    for (int k = 0; k < 3; ++k) {  // axis-aligned boxes: centre +- half-extent inside the root's
      const double h = cb[std::size_t(4 * k + 3)].get<double>(),
                   H = box[std::size_t(4 * k + 3)].get<double>();
      EXPECT_LE(cb[std::size_t(k)].get<double>() + h, box[std::size_t(k)].get<double>() + H + 1e-6);
      EXPECT_GE(cb[std::size_t(k)].get<double>() - h, box[std::size_t(k)].get<double>() - H - 1e-6);
    }
    const fs::path content = dir / c["content"]["uri"].get<std::string>();
    EXPECT_TRUE(fs::is_regular_file(content)) << content;
    for (const auto& id : check_content(content, o)) ids.push_back(id);
  }
  return ids;
}

TEST_F(GisTiles, BundleTilesetHasEveryBuildingOnceAndARigidRootTransform) {
  const CliRun r = run_cli("export " + q(path("berlin")) + " --3dtiles " + q(path("tiles")));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto bundle = helio::mapping::load_bundle_geometry(path("berlin"));
  std::size_t children = 0;
  const auto ids = check_tileset(path("tiles"), &children);
  EXPECT_EQ(children, 1u);
  std::multiset<std::string> got(ids.begin(), ids.end());
  ASSERT_EQ(ids.size(), bundle.buildings.size());
  for (const auto& b : bundle.buildings) EXPECT_EQ(got.count(b.id), 1u) << b.id;
  const json t = json::parse(helio::test::read_file(path("tiles") / "tileset.json"));
  EXPECT_EQ(origin_of(t["extras"]["origin"]).lat_deg, bundle.metadata.origin.lat_deg);

  // Written again over itself: replaced; over a folder that is not a tileset: refused, untouched.
  EXPECT_EQ(run_cli("export " + q(path("berlin")) + " --3dtiles " + q(path("tiles"))).exit_code, 0);
  fs::create_directories(path("mine"));
  std::ofstream(path("mine") / "notes.txt") << "keep";
  const CliRun refused = run_cli("export " + q(path("berlin")) + " --3dtiles " + q(path("mine")));
  EXPECT_NE(refused.exit_code, 0);
  EXPECT_NE(refused.output.find("not a tileset"), std::string::npos) << refused.output;
  EXPECT_EQ(helio::test::read_file(path("mine") / "notes.txt"), "keep");
  EXPECT_FALSE(fs::exists(path("mine") / "tileset.json"));
}

TEST_F(GisTiles, CityTilesetHasOneChildPerTileAndEveryOwnedBuildingOnce) {
  const CliRun c = run_cli("import " + q(kBerlin / "tile_3900_5819.gml") + " " +
                           q(kBerlin / "tile_3910_5819.gml") +
                           " --tile-size 500 --resolution 8 --out " + q(path("city")));
  ASSERT_EQ(c.exit_code, 0) << c.output;
  const CliRun r = run_cli("export " + q(path("city")) + " --3dtiles " + q(path("ctiles")) +
                           " --out " + q(path("city.glb")));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const json city = json::parse(helio::test::read_file(path("city") / "city.json"));
  // Truth: each tile bundle's meshes minus the copies of neighbours' buildings.
  std::multiset<std::string> owned;
  std::size_t tiles_with_buildings = 0;
  for (const auto& tile : city["tiles"]) {
    const auto b =
        helio::mapping::load_bundle_geometry(path("city") / tile["file"].get<std::string>());
    const std::set<std::string> neighbours(b.metadata.neighbour_buildings.begin(),
                                           b.metadata.neighbour_buildings.end());
    std::size_t n = 0;
    for (const auto& m : b.buildings)
      if (!neighbours.count(m.id)) owned.insert(m.id), ++n;
    tiles_with_buildings += n > 0;
  }
  std::size_t children = 0;
  const auto ids = check_tileset(path("ctiles"), &children);
  EXPECT_EQ(children, tiles_with_buildings);
  EXPECT_GT(children, 1u);
  std::multiset<std::string> got(ids.begin(), ids.end());
  EXPECT_EQ(got, owned);
  // The root frame is one of the tiles' frames, and city.glb says the same.
  const json t = json::parse(helio::test::read_file(path("ctiles") / "tileset.json"));
  const auto o = origin_of(t["extras"]["origin"]);
  bool is_tile_origin = false;
  for (const auto& tile : city["tiles"])
    is_tile_origin = is_tile_origin || (tile["origin"]["lat"].get<double>() == o.lat_deg &&
                                        tile["origin"]["lon"].get<double>() == o.lon_deg);
  EXPECT_TRUE(is_tile_origin);
  const Glb g = parse_glb(path("city.glb"));
  EXPECT_EQ(g.gltf["asset"]["extras"]["georeference"]["crs"], city["crs"]);
  expect_enu_to_ecef(column_major(g.gltf["asset"]["extras"]["georeference"]["enu_to_ecef"]), o);
}

}  // namespace
