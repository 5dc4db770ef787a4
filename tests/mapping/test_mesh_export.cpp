// Mesh export: the bundle PLY round trip, and .glb/.gltf/.ply/.obj re-read by assimp (an
// independent reader) with the documented axes, object names and attributes.
#include "helio/mapping/errors.hpp"
#include "helio/mapping/mesh_export.hpp"

#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <gtest/gtest.h>
#include <unistd.h>
#include <assimp/Importer.hpp>
#include <nlohmann/json.hpp>

#include <fstream>
#include <map>
#include <set>

namespace {

namespace fs = std::filesystem;
using helio::mapping::CityMesh;
using helio::mapping::export_city_mesh;
using helio::mapping::export_meshes;
using helio::mapping::ExportMesh;
using helio::mapping::read_ply_mesh;
using helio::mapping::write_ply_mesh;

/// Two buildings: a unit cube at the origin (building 0) and a tetrahedron (building 1)
/// with coordinates that floats cannot hold exactly (to test the double round trip).
CityMesh two_buildings() {
  CityMesh m;
  for (int i = 0; i < 8; ++i) {
    m.vertices.emplace_back(i & 1, (i >> 1) & 1, (i >> 2) & 1);
  }
  // Cube faces, counter-clockwise from outside.
  const std::uint32_t quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                                     {1, 3, 7, 5}, {3, 2, 6, 7}, {2, 0, 4, 6}};
  for (const auto& q : quads) {
    m.triangles.push_back({q[0], q[1], q[2]});
    m.triangles.push_back({q[0], q[2], q[3]});
    m.triangle_building.insert(m.triangle_building.end(), {0, 0});
  }
  const std::uint32_t base = 8;
  m.vertices.emplace_back(1234.5678901234, -987.654321012, 0.1);
  m.vertices.emplace_back(1240.0, -987.654321012, 0.1);
  m.vertices.emplace_back(1234.5678901234, -980.0, 0.1);
  m.vertices.emplace_back(1234.5678901234, -987.654321012, 7.3);
  for (const auto& t :
       std::vector<std::array<std::uint32_t, 3>>{{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {0, 3, 2}}) {
    m.triangles.push_back({base + t[0], base + t[1], base + t[2]});
    m.triangle_building.push_back(1);
  }
  return m;
}

class MeshExport : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("helio_export_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(MeshExport, PlyRoundTripIsExact) {
  const CityMesh m = two_buildings();
  const fs::path p = dir_ / "mesh.ply";
  write_ply_mesh(m, p);
  const CityMesh r = read_ply_mesh(p);
  ASSERT_EQ(r.vertices.size(), m.vertices.size());
  for (std::size_t i = 0; i < m.vertices.size(); ++i) EXPECT_EQ(r.vertices[i], m.vertices[i]);
  EXPECT_EQ(r.triangles, m.triangles);
  EXPECT_EQ(r.triangle_building, m.triangle_building);
  // Only the final file is left in the directory (the temporary was renamed).
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()), 1);

  // assimp, an independent PLY reader, sees 12 vertices and 16 triangles.
  Assimp::Importer importer;
  const aiScene* s = importer.ReadFile(p.string(), aiProcess_ValidateDataStructure);
  ASSERT_NE(s, nullptr) << importer.GetErrorString();
  ASSERT_EQ(s->mNumMeshes, 1u);
  EXPECT_EQ(s->mMeshes[0]->mNumFaces, 16u);
  EXPECT_NEAR(s->mMeshes[0]->mVertices[8].x, 1234.5678901234, 1e-3);
}

TEST_F(MeshExport, PlyReaderRejectsBrokenFiles) {
  const CityMesh m = two_buildings();
  const fs::path p = dir_ / "mesh.ply";
  write_ply_mesh(m, p);
  std::ifstream in(p, std::ios::binary);
  const std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  auto expect_error = [&](const std::string& content, const std::string& needle) {
    const fs::path q = dir_ / "bad.ply";
    std::ofstream(q, std::ios::binary) << content;
    try {
      read_ply_mesh(q);
      ADD_FAILURE() << "no exception for " << needle;
    } catch (const helio::InputError& e) {
      EXPECT_NE(std::string(e.what()).find(q.string()), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_error("", "empty");
  expect_error(bytes.substr(0, bytes.size() - 1), "truncated");
  expect_error(bytes.substr(0, 40), "not a PLY");
  expect_error("ply\nformat ascii 1.0\nend_header\n", "binary_little_endian");
  // A face index out of range: the last face's first index is at size - 16.
  std::string bad = bytes;
  const std::uint32_t big = 99;
  std::memcpy(bad.data() + bad.size() - 16, &big, 4);
  expect_error(bad, "refers to vertex 99");
}

/// Reads `p` with assimp and returns, per node name, the world-space vertices of its mesh.
std::map<std::string, std::vector<aiVector3D>> read_back(const fs::path& p, const aiScene** out,
                                                         Assimp::Importer& importer) {
  const aiScene* s = importer.ReadFile(p.string(), aiProcess_ValidateDataStructure);
  *out = s;
  std::map<std::string, std::vector<aiVector3D>> by_name;
  if (s == nullptr) return by_name;
  std::function<void(const aiNode*, aiMatrix4x4)> visit = [&](const aiNode* n, aiMatrix4x4 parent) {
    const aiMatrix4x4 world = parent * n->mTransformation;
    for (unsigned k = 0; k < n->mNumMeshes; ++k) {
      const aiMesh* mesh = s->mMeshes[n->mMeshes[k]];
      auto& v = by_name[n->mNumMeshes == 1 ? n->mName.C_Str() : mesh->mName.C_Str()];
      for (unsigned i = 0; i < mesh->mNumVertices; ++i) v.push_back(world * mesh->mVertices[i]);
    }
    for (unsigned c = 0; c < n->mNumChildren; ++c) visit(n->mChildren[c], world);
  };
  visit(s->mRootNode, aiMatrix4x4{});
  return by_name;
}

TEST_F(MeshExport, GlbAndObjAreYUpWithOneObjectPerBuilding) {
  const CityMesh m = two_buildings();
  const std::vector<std::string> ids = {"w1", "r2"};
  for (const char* name : {"city.glb", "city.gltf", "city.obj"}) {
    const fs::path p = dir_ / name;
    export_city_mesh(m, ids, p);
    Assimp::Importer importer;
    const aiScene* s = nullptr;
    const auto by_name = read_back(p, &s, importer);
    ASSERT_NE(s, nullptr) << name << ": " << importer.GetErrorString();
    ASSERT_EQ(by_name.count("w1"), 1u) << name;
    ASSERT_EQ(by_name.count("r2"), 1u) << name;
    // Cube: only its own 8 vertices; in the file (x, z, -y) of ENU (x, y, z).
    std::set<std::array<float, 3>> cube;
    for (const auto& v : by_name.at("w1")) cube.insert({v.x, v.y, v.z});
    std::set<std::array<float, 3>> expected;
    for (int i = 0; i < 8; ++i) {
      const float x = static_cast<float>(i & 1), y = static_cast<float>((i >> 1) & 1),
                  z = static_cast<float>((i >> 2) & 1);
      expected.insert({x, z, -y});
    }
    EXPECT_EQ(cube, expected) << name;
    // Tetrahedron apex (1234.5678901234, -987.654321012, 7.3) -> (x, 7.3, 987.65...).
    bool apex = false;
    for (const auto& v : by_name.at("r2")) {
      apex = apex || (std::abs(v.x - 1234.5679f) < 1e-3f && std::abs(v.y - 7.3f) < 1e-4f &&
                      std::abs(v.z - 987.65432f) < 1e-3f);
    }
    EXPECT_TRUE(apex) << name;
  }
}

TEST_F(MeshExport, PlyExportKeepsBuildingIndexPerFace) {
  const CityMesh m = two_buildings();
  export_city_mesh(m, {"w1", "r2"}, dir_ / "city.ply");
  const CityMesh r = read_ply_mesh(dir_ / "city.ply");
  ASSERT_EQ(r.triangles.size(), 16u);
  // Building 0 has 12 triangles and building 1 has 4, in that order.
  for (std::size_t t = 0; t < 16; ++t) EXPECT_EQ(r.triangle_building[t], t < 12 ? 0u : 1u);
  EXPECT_EQ(r.vertices.size(), 12u);  // only the used vertices, per building
}

TEST_F(MeshExport, AttributesInGltfExtrasOrSidecar) {
  ExportMesh a;
  a.name = "vol0";
  a.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  a.triangles = {{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {0, 3, 2}};
  a.attributes = {{"building", std::string("w1")},
                  {"utc", std::string("2026-06-21T12:00:00Z")},
                  {"sun_azimuth_deg", 180.5},
                  {"slot", std::int64_t{7}},
                  {"lit", true}};
  ExportMesh b = a;
  b.name = "vol1";
  b.attributes = {{"building", std::string("r2")}};

  // glTF: the attributes are in the node's extras; assimp reads them back as metadata.
  const fs::path glb = dir_ / "shadow.glb";
  export_meshes({a, b}, glb);
  Assimp::Importer importer;
  const aiScene* s = importer.ReadFile(glb.string(), 0);
  ASSERT_NE(s, nullptr) << importer.GetErrorString();
  const aiNode* n = s->mRootNode->FindNode("vol0");
  ASSERT_NE(n, nullptr);
  ASSERT_NE(n->mMetaData, nullptr);
  aiString building, utc;
  EXPECT_TRUE(n->mMetaData->Get("building", building));
  EXPECT_STREQ(building.C_Str(), "w1");
  EXPECT_TRUE(n->mMetaData->Get("utc", utc));
  EXPECT_STREQ(utc.C_Str(), "2026-06-21T12:00:00Z");

  // OBJ: a sidecar JSON in mesh order.
  const fs::path obj = dir_ / "shadow.obj";
  export_meshes({a, b}, obj);
  std::ifstream side(obj.string() + ".attributes.json");
  ASSERT_TRUE(side.good());
  const auto doc = nlohmann::json::parse(side);
  ASSERT_EQ(doc.at("meshes").size(), 2u);
  EXPECT_EQ(doc["meshes"][0]["name"], "vol0");
  EXPECT_EQ(doc["meshes"][0]["attributes"]["building"], "w1");
  EXPECT_EQ(doc["meshes"][0]["attributes"]["sun_azimuth_deg"], 180.5);
  EXPECT_EQ(doc["meshes"][0]["attributes"]["slot"], 7);
  EXPECT_EQ(doc["meshes"][0]["attributes"]["lit"], true);
  EXPECT_EQ(doc["meshes"][1]["attributes"]["building"], "r2");
}

TEST_F(MeshExport, UnknownExtensionListsSupported) {
  try {
    export_city_mesh(two_buildings(), {"a", "b"}, dir_ / "city.stl");
    ADD_FAILURE() << "no exception";
  } catch (const helio::InputError& e) {
    EXPECT_NE(std::string(e.what()).find(".glb, .gltf, .ply, .obj"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir_ / "city.stl"));
  // Too few ids for the building indices.
  EXPECT_THROW(export_city_mesh(two_buildings(), {"a"}, dir_ / "city.glb"), helio::InputError);
}

}  // namespace
