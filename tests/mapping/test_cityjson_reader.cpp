// CityJSON importer against counts computed here from the raw JSON, the files' own metadata,
// PROVENANCE.md, and small hand-made files whose vertex positions are worked out by hand.
#include "helio/mapping/errors.hpp"
#include "helio/mapping/importers.hpp"

#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <set>
#include <string>

#include <unistd.h>

namespace {

namespace fs = std::filesystem;
using helio::InputError;
using helio::mapping::Building;
using helio::mapping::ImportOptions;
using helio::mapping::read_cityjson;
using helio::mapping::SourceModel;
using nlohmann::json;

const fs::path kCities = fs::path(HELIO_ASSETS_DIR) / "cities";
const fs::path kData = fs::path(HELIO_TEST_DATA_DIR) / "cityjson";

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = fs::temp_directory_path() /
            ("helio_cityjson_" + std::string(info->name()) + "_" + std::to_string(::getpid()));
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  fs::path write(const std::string& name, const std::string& content) const {
    const fs::path p = path_ / name;
    std::ofstream(p, std::ios::binary) << content;
    return p;
  }

 private:
  fs::path path_;
};

// Counts CityObjects by type, straight from the JSON.
std::map<std::string, std::size_t> count_types(const json& j) {
  std::map<std::string, std::size_t> n;
  for (const auto& [id, o] : j["CityObjects"].items()) ++n[o["type"].get<std::string>()];
  return n;
}
std::map<std::string, std::size_t> count_types(const fs::path& p) {
  return count_types(json::parse(slurp(p)));
}

void expect_sane_meshes(const SourceModel& m) {
  for (const Building& b : m.buildings) {
    EXPECT_GE(b.triangles.size(), 4u) << b.id;
    for (const auto& t : b.triangles) {
      for (auto i : t) ASSERT_LT(i, b.vertices.size()) << b.id;
    }
    for (const auto& v : b.vertices) ASSERT_TRUE(v.allFinite()) << b.id;
  }
}

std::set<std::string> root_ids(const SourceModel& m) {
  std::set<std::string> ids;
  for (const Building& b : m.buildings) ids.insert(b.parent_id.empty() ? b.id : b.parent_id);
  return ids;
}

std::size_t parts(const SourceModel& m) {
  return static_cast<std::size_t>(
      std::count_if(m.buildings.begin(), m.buildings.end(),
                    [](const Building& b) { return !b.parent_id.empty(); }));
}

struct Box {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
};
Box bounds(const std::vector<Eigen::Vector3d>& vs) {
  Box box;
  for (const auto& v : vs) {
    box.lo = box.lo.cwiseMin(v);
    box.hi = box.hi.cwiseMax(v);
  }
  return box;
}
Box bounds(const SourceModel& m) {
  std::vector<Eigen::Vector3d> all;
  for (const Building& b : m.buildings) all.insert(all.end(), b.vertices.begin(), b.vertices.end());
  return bounds(all);
}

// Inside the file's own metadata.geographicalExtent [minx, miny, minz, maxx, maxy, maxz].
void expect_inside_extent(const SourceModel& m, const fs::path& file) {
  const json e = json::parse(slurp(file))["metadata"]["geographicalExtent"];
  const Box box = bounds(m);
  const double tol = 1e-3;
  EXPECT_GE(box.lo.x(), e[0].get<double>() - tol);
  EXPECT_GE(box.lo.y(), e[1].get<double>() - tol);
  EXPECT_GE(box.lo.z(), e[2].get<double>() - tol);
  EXPECT_LE(box.hi.x(), e[3].get<double>() + tol);
  EXPECT_LE(box.hi.y(), e[4].get<double>() + tol);
  EXPECT_LE(box.hi.z(), e[5].get<double>() + tol);
}

double area(const Building& b) {
  double a = 0;
  for (const auto& t : b.triangles) {
    a += 0.5 *
         (b.vertices[t[1]] - b.vertices[t[0]]).cross(b.vertices[t[2]] - b.vertices[t[0]]).norm();
  }
  return a;
}

const Building& by_id(const SourceModel& m, const std::string& id) {
  const auto it = std::find_if(m.buildings.begin(), m.buildings.end(),
                               [&](const Building& b) { return b.id == id; });
  if (it == m.buildings.end()) throw std::runtime_error("no building " + id);
  return *it;
}

template <typename F>
std::string input_error(F&& f, const std::string& file_name) {
  try {
    f();
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind(file_name, 0), 0u) << what;  // starts with the file name
    return what;
  }
  ADD_FAILURE() << "no InputError for " << file_name;
  return {};
}

// ---- real data ------------------------------------------------------------------------------

TEST(CityJsonReader, ZurichBuildingsAndParts) {
  const fs::path file = kCities / "zurich" / "zurich_subset_lod2.city.json";
  const auto types = count_types(file);
  ASSERT_EQ(types.at("Building"), 49u);       // PROVENANCE.md: 49 Building
  ASSERT_EQ(types.at("BuildingPart"), 161u);  // and 161 BuildingPart
  const SourceModel m = read_cityjson(file, {});
  EXPECT_EQ(m.format, "CityJSON 1.1");
  EXPECT_EQ(m.crs, "EPSG:2056");
  // All geometry is in the parts; each part names its Building.
  EXPECT_EQ(parts(m), 161u);
  EXPECT_EQ(root_ids(m).size(), 49u);
  expect_sane_meshes(m);
  expect_inside_extent(m, file);
}

TEST(CityJsonReader, DelftOnlyBuildings) {
  const fs::path file = kCities / "delft" / "delft.city.json";
  const json j = json::parse(slurp(file));
  const auto types = count_types(j);
  ASSERT_EQ(types.at("Building"), 160u);
  const SourceModel m = read_cityjson(file, {});
  EXPECT_EQ(m.format, "CityJSON 2.0");
  EXPECT_EQ(m.crs, "EPSG:7415");
  EXPECT_EQ(m.buildings.size(), 160u);  // roads, land use, vegetation, water left out
  EXPECT_EQ(parts(m), 0u);
  expect_sane_meshes(m);
  expect_inside_extent(m, file);
  // measuredHeight as in the JSON for every building that has it.
  for (const Building& b : m.buildings) {
    const json& attrs = j["CityObjects"][b.id]["attributes"];
    if (attrs.contains("measuredHeight")) {
      EXPECT_DOUBLE_EQ(b.height_m, attrs["measuredHeight"].get<double>()) << b.id;
    }
  }
}

TEST(CityJsonReader, RotterdamHasNoCrs) {
  const fs::path file = kCities / "rotterdam" / "rotterdam_subset.city.json";
  const SourceModel m = read_cityjson(file, {});
  EXPECT_EQ(m.buildings.size(), count_types(file).at("Building"));
  EXPECT_EQ(m.buildings.size(), 16u);  // PROVENANCE.md
  EXPECT_EQ(m.crs, "");                // the file declares none; the caller must supply one
  expect_sane_meshes(m);
  ImportOptions o;
  o.crs_override = "EPSG:28992";
  EXPECT_EQ(read_cityjson(file, o).crs, "EPSG:28992");
}

TEST(CityJsonReader, DenHaagPartsUnderTheirBuildings) {
  const fs::path file = kCities / "denhaag" / "DH_01_subs.city.json";
  const SourceModel m = read_cityjson(file, {});
  EXPECT_EQ(m.format, "CityJSON 1.1");
  // PROVENANCE.md: 4 Building + 8 BuildingPart.
  EXPECT_EQ(root_ids(m).size(), 4u);
  EXPECT_EQ(parts(m), 8u);
  const json j = json::parse(slurp(file));
  for (const Building& b : m.buildings) {
    const json& o = j["CityObjects"][b.id];
    if (o["type"] == "BuildingPart") {
      EXPECT_EQ(b.parent_id, o["parents"][0].get<std::string>()) << b.id;
    } else {
      EXPECT_EQ(b.parent_id, "") << b.id;
    }
  }
  expect_sane_meshes(m);
  expect_inside_extent(m, file);
}

// ---- crafted files --------------------------------------------------------------------------

// Template: unit cube [0,1]^3 (vertices-templates are not compressed by "transform").
// transform: v * 0.01 + (1000, 2000, 0).
//  cube-a: reference vertex (-99000, -198000, 0) -> (10, 20, 0), identity matrix
//          -> cube [10,11] x [20,21] x [0,1].
//  cube-b: reference vertex (-90000, -180000, 500) -> (100, 200, 5), matrix 2*I with
//          translation (1, 0, 0) -> p = 2 v + (1, 0, 0) + (100, 200, 5)
//          -> cube [101,103] x [200,202] x [5,7].
TEST(CityJsonReader, GeometryTemplates) {
  const SourceModel m = read_cityjson(kData / "template_cubes.city.json", {});
  EXPECT_EQ(m.format, "CityJSON 2.0");
  EXPECT_EQ(m.crs, "EPSG:7415");
  ASSERT_EQ(m.buildings.size(), 2u);  // the tree instance is not a building
  const Building& a = by_id(m, "cube-a");
  const Building& b = by_id(m, "cube-b");
  ASSERT_EQ(a.vertices.size(), 8u);
  ASSERT_EQ(b.vertices.size(), 8u);
  EXPECT_EQ(a.triangles.size(), 12u);
  EXPECT_EQ(b.triangles.size(), 12u);
  std::set<std::array<double, 3>> va, vb;
  for (const auto& v : a.vertices) va.insert({v.x(), v.y(), v.z()});
  for (const auto& v : b.vertices) vb.insert({v.x(), v.y(), v.z()});
  for (double x : {10.0, 11.0}) {
    for (double y : {20.0, 21.0}) {
      for (double z : {0.0, 1.0}) EXPECT_EQ(va.count({x, y, z}), 1u) << x << " " << y << " " << z;
    }
  }
  for (double x : {101.0, 103.0}) {
    for (double y : {200.0, 202.0}) {
      for (double z : {5.0, 7.0}) EXPECT_EQ(vb.count({x, y, z}), 1u) << x << " " << y << " " << z;
    }
  }
  EXPECT_NEAR(area(a), 6.0, 1e-9);   // 6 faces of 1 m^2
  EXPECT_NEAR(area(b), 24.0, 1e-9);  // 6 faces of 4 m^2
  EXPECT_DOUBLE_EQ(a.height_m, 1.0);
  EXPECT_TRUE(std::isnan(b.height_m));
}

// transform: x = 0.001 X + 85000, y = 0.001 Y + 447000, z = 0.01 Z - 2.
//  house: X 0..10000, Y 0..5000, Z 0..300 -> box [85000,85010] x [447000,447005] x [-2,1],
//         surface 2 (10*5 + 10*3 + 5*3) = 190 m^2, 12 triangles.
//  annex (BuildingPart of house): floor X 10000..14000 -> 4 m x 5 m = 20 m^2 (2 triangles);
//         wall x = 85010, y 0..5 m, z -2..-0.5 (7.5 m^2) with a triangular hole of base 3 m
//         (y 447001..447004 at z -1.5) and apex z -1 (area 0.75): 6.75 m^2, and 4 + 3
//         vertices with one hole triangulate into 7 + 2 - 2 = 7 triangles.
TEST(CityJsonReader, TransformAndVersion10) {
  const SourceModel m = read_cityjson(kData / "transform_v10.city.json", {});
  EXPECT_EQ(m.format, "CityJSON 1.0");
  EXPECT_EQ(m.crs, "EPSG:7415");      // metadata.referenceSystem "urn:ogc:def:crs:EPSG::7415"
  ASSERT_EQ(m.buildings.size(), 2u);  // the road is skipped
  const Building& house = by_id(m, "house");
  const Box box = bounds(house.vertices);
  EXPECT_DOUBLE_EQ(box.lo.x(), 85000.0);
  EXPECT_DOUBLE_EQ(box.hi.x(), 85010.0);
  EXPECT_DOUBLE_EQ(box.lo.y(), 447000.0);
  EXPECT_DOUBLE_EQ(box.hi.y(), 447005.0);
  EXPECT_DOUBLE_EQ(box.lo.z(), -2.0);
  EXPECT_DOUBLE_EQ(box.hi.z(), 1.0);
  EXPECT_EQ(house.vertices.size(), 8u);
  EXPECT_EQ(house.triangles.size(), 12u);
  EXPECT_NEAR(area(house), 190.0, 1e-6);
  EXPECT_EQ(house.parent_id, "");
  EXPECT_DOUBLE_EQ(house.height_m, 3.0);
  EXPECT_EQ(house.storeys, 1);

  const Building& annex = by_id(m, "annex");
  EXPECT_EQ(annex.parent_id, "house");
  EXPECT_EQ(annex.triangles.size(), 9u);
  EXPECT_NEAR(area(annex), 20.0 + 6.75, 1e-6);
  EXPECT_DOUBLE_EQ(annex.height_m, 1.5);  // given as the string "1.5"
  EXPECT_EQ(annex.storeys, -1);
}

// two-lods: LoD 1.2 box 10 x 10 x 3, LoD 2.2 box 10 x 10 x 6, LoD 2.0 ground only.
// lod1-only: LoD 1.0 box 5 x 5 x 4.
TEST(CityJsonReader, LodChoice) {
  const fs::path file = kData / "lods.city.json";
  auto top = [](const Building& b) { return bounds(b.vertices).hi.z(); };

  const SourceModel def = read_cityjson(file, {});
  ASSERT_EQ(def.buildings.size(), 2u);
  EXPECT_DOUBLE_EQ(top(by_id(def, "two-lods")), 6.0);       // highest present: 2.2
  EXPECT_EQ(by_id(def, "two-lods").triangles.size(), 12u);  // 2.2 alone, not 2.0 as well
  EXPECT_DOUBLE_EQ(top(by_id(def, "lod1-only")), 4.0);

  ImportOptions lod1;
  lod1.lod = 1;
  const SourceModel m1 = read_cityjson(file, lod1);
  ASSERT_EQ(m1.buildings.size(), 2u);
  EXPECT_DOUBLE_EQ(top(by_id(m1, "two-lods")), 3.0);  // 1.2

  ImportOptions lod2;
  lod2.lod = 2;
  const SourceModel m2 = read_cityjson(file, lod2);
  ASSERT_EQ(m2.buildings.size(), 1u);           // lod1-only has no LoD 2.x
  EXPECT_DOUBLE_EQ(top(m2.buildings[0]), 6.0);  // 2.2 beats 2.0
  EXPECT_FALSE(m2.warnings.empty());

  ImportOptions lod3;
  lod3.lod = 3;
  const std::string what = input_error([&] { read_cityjson(file, lod3); }, file.string());
  EXPECT_NE(what.find("no buildings found at LoD 3"), std::string::npos) << what;
}

// ---- broken input ---------------------------------------------------------------------------

TEST(CityJsonReader, EmptyFile) {
  TempDir dir;
  const fs::path p = dir.write("empty.city.json", "");
  const std::string what = input_error([&] { read_cityjson(p, {}); }, p.string());
  EXPECT_NE(what.find("empty"), std::string::npos) << what;
}

TEST(CityJsonReader, TruncatedFile) {
  TempDir dir;
  const std::string text = slurp(kCities / "zurich" / "zurich_subset_lod2.city.json");
  const std::string half = text.substr(0, text.size() / 2);
  const fs::path p = dir.write("half.city.json", half);
  const std::string what = input_error([&] { read_cityjson(p, {}); }, p.string());
  // The input ends on the last line of the half (the file has ~52,000 lines).
  const std::size_t last_line =
      1 + static_cast<std::size_t>(std::count(half.begin(), half.end(), '\n'));
  EXPECT_NE(what.find("line " + std::to_string(last_line) + ","), std::string::npos) << what;
  EXPECT_NE(what.find("malformed JSON"), std::string::npos) << what;
}

TEST(CityJsonReader, MalformedJsonGivesLine) {
  TempDir dir;
  const fs::path p = dir.write("bad.city.json",
                               "{\n"
                               "  \"type\": \"CityJSON\",\n"
                               "  \"version\": \"2.0\",\n"
                               "  \"CityObjects\": { \"a\": { \"type\": \"Building\" }, },\n"
                               "  \"vertices\": []\n"
                               "}\n");
  // The stray comma before '}' on line 4.
  const std::string what = input_error([&] { read_cityjson(p, {}); }, p.string());
  EXPECT_NE(what.find("line 4,"), std::string::npos) << what;
}

TEST(CityJsonReader, WrongKindOfFile) {
  const fs::path gml = kCities / "berlin" / "kreuzberg_3910_5817.gml";
  EXPECT_NE(input_error([&] { read_cityjson(gml, {}); }, gml.string()).find("not a CityJSON file"),
            std::string::npos);
  TempDir dir;
  const fs::path geojson =
      dir.write("x.geojson", R"({"type": "FeatureCollection", "features": []})");
  EXPECT_NE(input_error([&] { read_cityjson(geojson, {}); }, geojson.string())
                .find("not a CityJSON file"),
            std::string::npos);
}

TEST(CityJsonReader, VertexIndexOutOfRangeNamesObject) {
  TempDir dir;
  const fs::path p = dir.write("range.city.json", R"({
    "type": "CityJSON", "version": "2.0",
    "CityObjects": { "broken-house": { "type": "Building", "geometry": [
      { "type": "MultiSurface", "lod": "1", "boundaries": [[[0, 1, 7]]] } ] } },
    "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
  })");
  const std::string what = input_error([&] { read_cityjson(p, {}); }, p.string());
  EXPECT_NE(what.find("broken-house"), std::string::npos) << what;
  EXPECT_NE(what.find("out of range"), std::string::npos) << what;
}

TEST(CityJsonReader, BadTransform) {
  TempDir dir;
  const fs::path p = dir.write("transform.city.json", R"({
    "type": "CityJSON", "version": "2.0",
    "transform": { "scale": [0.001, "NaN", 0.001], "translate": [0, 0, 0] },
    "CityObjects": {}, "vertices": []
  })");
  const std::string what = input_error([&] { read_cityjson(p, {}); }, p.string());
  EXPECT_NE(what.find("transform"), std::string::npos) << what;
}

TEST(CityJsonReader, NoBuildings) {
  TempDir dir;
  const fs::path p = dir.write("roads.city.json", R"({
    "type": "CityJSON", "version": "2.0",
    "CityObjects": { "r": { "type": "Road", "geometry": [
      { "type": "MultiSurface", "lod": "1", "boundaries": [[[0, 1, 2]]] } ] } },
    "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
  })");
  const std::string what = input_error([&] { read_cityjson(p, {}); }, p.string());
  EXPECT_NE(what.find("no buildings found"), std::string::npos) << what;
}

}  // namespace
