// assimp importer and the reader dispatch: crafted unit cubes with known coordinates, the
// y-up rotation, georeference options and broken input.
#include "helio/mapping/errors.hpp"
#include "helio/mapping/importers.hpp"

#include <gtest/gtest.h>
#include <unistd.h>
#include <Eigen/Geometry>

#include <algorithm>
#include <fstream>
#include <set>

namespace {

namespace fs = std::filesystem;
using helio::mapping::Building;
using helio::mapping::GeoPoint;
using helio::mapping::ImportOptions;
using helio::mapping::read_city_file;
using helio::mapping::read_mesh;
using helio::mapping::UpAxis;

const fs::path kData = HELIO_TEST_DATA_DIR;
const fs::path kAssets = HELIO_ASSETS_DIR;

ImportOptions with_crs(const std::string& crs, UpAxis up = UpAxis::kZ) {
  ImportOptions o;
  o.crs_override = crs;
  o.up_axis = up;
  return o;
}

std::set<std::array<double, 3>> vertex_set(const Building& b) {
  std::set<std::array<double, 3>> s;
  for (const auto& v : b.vertices) s.insert({v.x(), v.y(), v.z()});
  return s;
}

/// The 8 corners of the box [x0, x0+dx] x [y0, y0+dy] x [z0, z0+dz].
std::set<std::array<double, 3>> box(double x0, double y0, double z0, double dx = 1, double dy = 1,
                                    double dz = 1) {
  std::set<std::array<double, 3>> s;
  for (int i = 0; i < 8; ++i) {
    s.insert({x0 + (i & 1) * dx, y0 + ((i >> 1) & 1) * dy, z0 + ((i >> 2) & 1) * dz});
  }
  return s;
}

/// Sum over triangles of the signed volume of the tetrahedron with the origin: the enclosed
/// volume for a closed, outward-oriented mesh (divergence theorem).
double signed_volume(const Building& b) {
  double v = 0;
  for (const auto& t : b.triangles) {
    v += b.vertices[t[0]].dot(b.vertices[t[1]].cross(b.vertices[t[2]])) / 6.0;
  }
  return v;
}

TEST(MeshReader, ObjUnitCube) {
  const auto model = read_mesh(kData / "mesh/cube.obj", with_crs("EPSG:25833"));
  EXPECT_EQ(model.crs, "EPSG:25833");
  ASSERT_EQ(model.buildings.size(), 1u);
  const Building& b = model.buildings[0];
  EXPECT_EQ(b.id, "cube");
  EXPECT_EQ(vertex_set(b), box(0, 0, 0));
  EXPECT_EQ(b.vertices.size(), 8u);    // JoinIdenticalVertices
  EXPECT_EQ(b.triangles.size(), 12u);  // 6 quads triangulated
  // The file's faces are counter-clockwise from outside: volume +1 m^3.
  EXPECT_NEAR(signed_volume(b), 1.0, 1e-12);
}

TEST(MeshReader, ObjYUpRotation) {
  // (x, y, z) -> (x, -z, y): the cube [0,1]^3 becomes [0,1] x [-1,0] x [0,1]; a rotation
  // keeps the orientation, so the volume stays +1.
  const auto model = read_mesh(kData / "mesh/cube.obj", with_crs("EPSG:25833", UpAxis::kY));
  ASSERT_EQ(model.buildings.size(), 1u);
  EXPECT_EQ(vertex_set(model.buildings[0]), box(0, -1, 0));
  EXPECT_NEAR(signed_volume(model.buildings[0]), 1.0, 1e-12);
}

TEST(MeshReader, GltfNodeTransformAndYUp) {
  // cube.gltf: the unit cube in node "cube_node" translated by (10, 20, 30) (glTF, y up).
  ImportOptions options;
  options.origin = GeoPoint{48.1, 11.5, 500};
  options.up_axis = UpAxis::kY;
  const auto model = read_mesh(kData / "mesh/cube.gltf", options);
  EXPECT_EQ(model.crs, "LOCAL");
  ASSERT_EQ(model.buildings.size(), 1u);
  const Building& b = model.buildings[0];
  EXPECT_EQ(b.id, "cube_node");
  // [10,11] x [20,21] x [30,31] -> (x, -z, y): [10,11] x [-31,-30] x [20,21].
  EXPECT_EQ(vertex_set(b), box(10, -31, 20));
  EXPECT_EQ(b.triangles.size(), 12u);

  const auto z_up = read_mesh(kData / "mesh/cube.gltf", with_crs("EPSG:4978"));
  EXPECT_EQ(vertex_set(z_up.buildings.at(0)), box(10, 20, 30));
}

TEST(MeshReader, NeedsCrsOrOrigin) {
  try {
    read_mesh(kData / "mesh/cube.obj", ImportOptions{});
    ADD_FAILURE() << "no exception";
  } catch (const helio::CrsError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("--crs"), std::string::npos) << what;
    EXPECT_NE(what.find("--origin"), std::string::npos) << what;
  }
  EXPECT_THROW(read_city_file(kData / "mesh/cube.obj", ImportOptions{}), helio::CrsError);
}

class BadFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("helio_mesh_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path write(const std::string& name, const std::string& bytes) {
    std::ofstream(dir_ / name, std::ios::binary) << bytes;
    return dir_ / name;
  }
  static std::string slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  }
  /// read_city_file throws InputError naming the file and containing `needle`.
  static void expect_input_error(const fs::path& p, const std::string& needle) {
    try {
      read_city_file(p, with_crs("EPSG:25833"));
      ADD_FAILURE() << p << ": no exception";
    } catch (const helio::InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(p.string()), std::string::npos) << what;
      EXPECT_NE(what.find(needle), std::string::npos) << what;
    }
  }
  fs::path dir_;
};

TEST_F(BadFiles, EmptyFiles) {
  for (const char* name : {"a.osm", "a.pbf", "a.obj", "a.ply", "a.glb", "a.gml", "a.json"}) {
    expect_input_error(write(name, ""), "file is empty");
  }
}

TEST_F(BadFiles, TruncatedFiles) {
  // OBJ cut inside the vertex list: no faces left.
  const std::string obj = slurp(kData / "mesh/cube.obj");
  expect_input_error(write("cut.obj", obj.substr(0, obj.find("v 1 1 1"))), "");
  // glTF cut in the middle of its JSON.
  const std::string gltf = slurp(kData / "mesh/cube.gltf");
  expect_input_error(write("cut.gltf", gltf.substr(0, gltf.size() / 2)), "");
  // Binary PLY whose body is shorter than its header promises.
  const std::string ply =
      "ply\nformat binary_little_endian 1.0\nelement vertex 8\nproperty float x\n"
      "property float y\nproperty float z\nelement face 12\n"
      "property list uchar int vertex_indices\nend_header\n" +
      std::string(40, '\0');
  expect_input_error(write("cut.ply", ply), "");
  // GLB: valid header magic, then nothing.
  expect_input_error(write("cut.glb", std::string("glTF\x02\0\0\0\xff\0\0\0", 12)), "");
  // OSM XML and PBF cut in half.
  const std::string osm = slurp(kAssets / "cities/munich/munich_10.068_48.135_10.071_48.137.osm");
  expect_input_error(write("cut.osm", osm.substr(0, osm.size() / 2)), "");
  const std::string pbf = slurp(kAssets / "cities/monaco/monaco.osm.pbf");
  expect_input_error(write("cut.osm.pbf", pbf.substr(0, pbf.size() / 3)), "");
}

TEST_F(BadFiles, UnknownExtensionAndMissingFile) {
  const auto p = write("city.foo", "hello");
  try {
    read_city_file(p, ImportOptions{});
    ADD_FAILURE() << "no exception";
  } catch (const helio::InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(p.string() + ": unsupported format '.foo'; supported: "), std::string::npos)
        << what;
    EXPECT_NE(what.find(".osm.pbf"), std::string::npos) << what;
    EXPECT_NE(what.find("*.obj"), std::string::npos) << what;  // from assimp's list
  }
  EXPECT_THROW(read_city_file(dir_ / "missing.gml", ImportOptions{}), helio::InputError);
  // An .xml that is neither OSM nor CityGML, a .json that is not CityJSON.
  expect_input_error(write("x.xml", "<?xml version=\"1.0\"?>\n<svg></svg>\n"),
                     "root element 'svg'");
  expect_input_error(write("x.json", "{\"type\": \"FeatureCollection\"}"), "CityJSON");
}

TEST_F(BadFiles, DispatchSniffsXmlRoot) {
  // An OSM file named .xml goes to the OSM reader.
  const auto p = dir_ / "heights.xml";
  fs::copy_file(kData / "osm/heights.osm", p);
  const auto model = read_city_file(p, ImportOptions{});
  EXPECT_EQ(model.format, "OSM XML");
  EXPECT_FALSE(model.buildings.empty());
  // CityGML named .xml goes to the CityGML reader; CityJSON named .json (its "type" comes
  // after all CityObjects in this 3D BAG file) to the CityJSON reader.
  const auto gml = read_city_file(kAssets / "cities/small/delft-citygml2.xml", ImportOptions{});
  EXPECT_NE(gml.format.find("CityGML"), std::string::npos) << gml.format;
  const auto json = dir_ / "delft.json";
  fs::copy_file(kAssets / "cities/delft/delft.city.json", json);
  const auto cj = read_city_file(json, ImportOptions{});
  EXPECT_NE(cj.format.find("CityJSON"), std::string::npos) << cj.format;
  // A mesh by extension through assimp.
  EXPECT_EQ(read_city_file(kData / "mesh/cube.obj", with_crs("EPSG:25833")).buildings.size(), 1u);
}

}  // namespace
