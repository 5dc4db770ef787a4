// CityGML importer against the data's own documentation (assets/cities/PROVENANCE.md), counts
// taken from the raw file text, and hand-made files whose geometry is known exactly.
#include "helio/mapping/errors.hpp"
#include "helio/mapping/importers.hpp"

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <set>
#include <sstream>
#include <string>
#include <string_view>

#include <unistd.h>

namespace helio::mapping::detail {
// Defined in mapping/src/citygml_reader.cpp.
std::string import_normalise_crs_name(std::string_view name);
}  // namespace helio::mapping::detail

namespace {

namespace fs = std::filesystem;
using helio::InputError;
using helio::mapping::Building;
using helio::mapping::ImportOptions;
using helio::mapping::read_citygml;
using helio::mapping::SourceModel;

const fs::path kCities = fs::path(HELIO_ASSETS_DIR) / "cities";
const fs::path kData = fs::path(HELIO_TEST_DATA_DIR) / "citygml";

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::size_t count_occurrences(const std::string& text, const std::string& needle) {
  std::size_t n = 0;
  for (auto p = text.find(needle); p != std::string::npos; p = text.find(needle, p + 1)) ++n;
  return n;
}

// A fresh temporary directory per test, removed at the end.
class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = fs::temp_directory_path() /
            ("helio_citygml_" + std::string(info->name()) + "_" + std::to_string(::getpid()));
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

// Every building is a usable mesh: at least a tetrahedron's worth of triangles, all indices
// valid, all coordinates finite.
void expect_sane_meshes(const SourceModel& m) {
  for (const Building& b : m.buildings) {
    EXPECT_GE(b.triangles.size(), 4u) << b.id;
    for (const auto& t : b.triangles) {
      for (auto i : t) ASSERT_LT(i, b.vertices.size()) << b.id;
    }
    for (const auto& v : b.vertices) ASSERT_TRUE(v.allFinite()) << b.id;
  }
}

// Buildings as the source counts them: an entry without parent, or the parent of a part.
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
Box bounds(const SourceModel& m) {
  Box box;
  for (const Building& b : m.buildings) {
    for (const auto& v : b.vertices) {
      box.lo = box.lo.cwiseMin(v);
      box.hi = box.hi.cwiseMax(v);
    }
  }
  return box;
}

double triangle_area(const Building& b, const helio::mapping::TriangleIndices& t) {
  return 0.5 *
         (b.vertices[t[1]] - b.vertices[t[0]]).cross(b.vertices[t[2]] - b.vertices[t[0]]).norm();
}

template <typename F>
void expect_input_error(F&& f, const std::string& file_name, const std::string& fragment) {
  try {
    f();
    ADD_FAILURE() << "no InputError; expected one mentioning \"" << fragment << "\"";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind(file_name, 0), 0u) << what;  // starts with the file name
    EXPECT_NE(what.find(fragment), std::string::npos) << what;
  }
}

// ---- real data ------------------------------------------------------------------------------

TEST(CityGmlReader, BerlinKreuzbergTile) {
  const fs::path file = kCities / "berlin" / "kreuzberg_3910_5817.gml";
  const SourceModel m = read_citygml(file, {});
  EXPECT_EQ(m.format, "CityGML 2.0");
  EXPECT_EQ(m.crs, "EPSG:25833");
  // PROVENANCE.md: 166 buildings; the file has 15 <bldg:BuildingPart> elements.
  EXPECT_EQ(root_ids(m).size(), 166u);
  EXPECT_EQ(count_occurrences(slurp(file), "<bldg:BuildingPart "), 15u);
  EXPECT_EQ(parts(m), 15u);
  expect_sane_meshes(m);

  // PROVENANCE.md: x 390997.7-391982.3, y 5817682.6-5818016.9, z 32.7-106.2 (rounded to 0.1).
  const Box box = bounds(m);
  EXPECT_NEAR(box.lo.x(), 390997.7, 0.06);
  EXPECT_NEAR(box.hi.x(), 391982.3, 0.06);
  EXPECT_NEAR(box.lo.y(), 5817682.6, 0.06);
  EXPECT_NEAR(box.hi.y(), 5818016.9, 0.06);
  EXPECT_NEAR(box.lo.z(), 32.7, 0.06);
  EXPECT_NEAR(box.hi.z(), 106.2, 0.06);

  // PROVENANCE.md: about 10,800 triangles of non-zero area once the ~620 polygons that the
  // solids refer to a second time are counted once (counting them twice gives ~1,800 more).
  std::size_t real = 0;
  for (const Building& b : m.buildings) {
    for (const auto& t : b.triangles) real += triangle_area(b, t) > 1e-6 ? 1 : 0;
  }
  EXPECT_GT(real, 10000u);
  EXPECT_LT(real, 11600u);

  // File text: <bldg:Building gml:id="BLDG_00030008004010f2"> has measuredHeight 22.67273.
  const auto it = std::find_if(m.buildings.begin(), m.buildings.end(),
                               [](const Building& b) { return b.id == "BLDG_00030008004010f2"; });
  ASSERT_NE(it, m.buildings.end());
  EXPECT_DOUBLE_EQ(it->height_m, 22.67273);
  EXPECT_EQ(it->storeys, -1);  // the file gives no storeysAboveGround
}

TEST(CityGmlReader, TokyoPlateauIsLatLonOrder) {
  const fs::path file = kCities / "tokyo" / "53395404_bldg_6697_op.gml";
  const SourceModel m = read_citygml(file, {});
  EXPECT_EQ(m.crs, "EPSG:6697");
  EXPECT_EQ(m.buildings.size(), 657u);
  EXPECT_EQ(root_ids(m).size(), 657u);
  expect_sane_meshes(m);
  // JIS X 0410 mesh 53395404: 1st level 5339 -> lat 53/1.5 = 35.3333, lon 100+39 = 139;
  // 2nd level 5,4 -> +5*5' lat, +4*7.5' lon -> 35.75, 139.5; 3rd level 0,4 -> +0*30" lat,
  // +4*45" lon -> tile lat 35.75-35.7583, lon 139.55-139.5625. Buildings cut by the tile
  // edge may stick out a little; the first coordinate must be latitude.
  const Box box = bounds(m);
  EXPECT_GT(box.lo.x(), 35.75 - 0.002);
  EXPECT_LT(box.hi.x(), 35.758333 + 0.002);
  EXPECT_GT(box.lo.y(), 139.55 - 0.002);
  EXPECT_LT(box.hi.y(), 139.5625 + 0.002);
  EXPECT_GT(box.lo.z(), 0.0);
  EXPECT_LT(box.hi.z(), 300.0);
  // 657 <bldg:measuredHeight> elements: every building has a height.
  for (const Building& b : m.buildings) EXPECT_TRUE(std::isfinite(b.height_m)) << b.id;
}

TEST(CityGmlReader, SmallDelftCityGml2) {
  const SourceModel m = read_citygml(kCities / "small" / "delft-citygml2.xml", {});
  EXPECT_EQ(m.format, "CityGML 2.0");
  EXPECT_EQ(m.crs, "EPSG:7415");
  EXPECT_EQ(m.buildings.size(), 3u);
  expect_sane_meshes(m);
}

TEST(CityGmlReader, SmallZurichCityGml1WithParts) {
  const fs::path file = kCities / "small" / "zurich-lod2-citygml1.xml";
  const SourceModel m = read_citygml(file, {});
  EXPECT_EQ(m.format, "CityGML 1.0");
  // srsName="CH1903" with coordinates like 683305 247425: the LV03 grid, EPSG:21781.
  EXPECT_EQ(m.crs, "EPSG:21781");
  EXPECT_EQ(root_ids(m).size(), 4u);
  EXPECT_EQ(count_occurrences(slurp(file), "<bldg:BuildingPart "), 6u);
  EXPECT_EQ(parts(m), 6u);
  expect_sane_meshes(m);
  EXPECT_FALSE(m.warnings.empty());  // libcitygml's external-reference messages
}

TEST(CityGmlReader, CrsOverrideWins) {
  ImportOptions o;
  o.crs_override = "EPSG:2056";
  const SourceModel m = read_citygml(kCities / "small" / "zurich-lod2-citygml1.xml", o);
  EXPECT_EQ(m.crs, "EPSG:2056");
}

// ---- crafted file: one building, LoD1 box 5 m high and LoD2 box 8 m high ----------------------

TEST(CityGmlReader, LodChoice) {
  const fs::path file = kData / "two_lods.gml";
  auto top = [](const SourceModel& m) { return bounds(m).hi.z(); };

  const SourceModel def = read_citygml(file, {});
  EXPECT_EQ(def.crs, "EPSG:25832");  // urn:adv:crs:ETRS89_UTM32*DE_DHHN92_NH, horizontal part
  ASSERT_EQ(def.buildings.size(), 1u);
  EXPECT_DOUBLE_EQ(top(def), 108.0);  // highest LoD (2) by default
  EXPECT_DOUBLE_EQ(def.buildings[0].height_m, 8.0);
  EXPECT_EQ(def.buildings[0].storeys, 3);
  // A box: 6 quads = 12 triangles of non-zero area on 8 corners (the LoD1 box is not mixed
  // in). GLU may add zero-area triangles at a ring's repeated vertex; validation drops those.
  std::size_t real = 0;
  for (const auto& t : def.buildings[0].triangles) {
    real += triangle_area(def.buildings[0], t) > 1e-9 ? 1 : 0;
  }
  EXPECT_EQ(real, 12u);
  EXPECT_EQ(def.buildings[0].vertices.size(), 8u);
  double area = 0;
  for (const auto& t : def.buildings[0].triangles) area += triangle_area(def.buildings[0], t);
  EXPECT_NEAR(area, 2 * (10 * 10 + 10 * 8 + 10 * 8), 1e-6);  // 360 m^2

  ImportOptions lod1;
  lod1.lod = 1;
  EXPECT_DOUBLE_EQ(top(read_citygml(file, lod1)), 105.0);
  ImportOptions lod2;
  lod2.lod = 2;
  EXPECT_DOUBLE_EQ(top(read_citygml(file, lod2)), 108.0);
  ImportOptions lod3;
  lod3.lod = 3;
  expect_input_error([&] { read_citygml(file, lod3); }, file.string(),
                     "no buildings found at LoD 3");
}

TEST(CityGmlReader, CrsNames) {
  using helio::mapping::detail::import_normalise_crs_name;
  EXPECT_EQ(import_normalise_crs_name("EPSG:25833"), "EPSG:25833");
  EXPECT_EQ(import_normalise_crs_name("urn:ogc:def:crs:EPSG::25833"), "EPSG:25833");
  EXPECT_EQ(import_normalise_crs_name("urn:ogc:def:crs:EPSG:6.12:4326"), "EPSG:4326");
  EXPECT_EQ(import_normalise_crs_name("urn:ogc:def:crs:EPSG::6697"), "EPSG:6697");
  EXPECT_EQ(import_normalise_crs_name("http://www.opengis.net/def/crs/EPSG/0/7415"), "EPSG:7415");
  EXPECT_EQ(import_normalise_crs_name("https://www.opengis.net/def/crs/EPSG/0/2056"), "EPSG:2056");
  EXPECT_EQ(import_normalise_crs_name("urn:ogc:def:crs,crs:EPSG::25832,crs:EPSG::7837"),
            "EPSG:25832");
  // EPSG:25833 is ETRS89 / UTM zone 33N; DHHN92 heights are passed through.
  EXPECT_EQ(import_normalise_crs_name("urn:adv:crs:ETRS89_UTM33*DE_DHHN92_NH"), "EPSG:25833");
  // EPSG:31468 is DHDN / 3-degree Gauss-Kruger zone 4.
  EXPECT_EQ(import_normalise_crs_name("urn:adv:crs:DE_DHDN_3GK4*DE_DHHN92_NH"), "EPSG:31468");
  EXPECT_EQ(import_normalise_crs_name("CH1903+"), "EPSG:2056");
  EXPECT_EQ(import_normalise_crs_name("urn:ogc:def:crs:OGC:1.3:CRS84"), "OGC:CRS84");
  EXPECT_EQ(import_normalise_crs_name("Local grid 7"), "");
  EXPECT_EQ(import_normalise_crs_name(""), "");
}

// ---- broken input -----------------------------------------------------------------------------

TEST(CityGmlReader, EmptyFile) {
  TempDir dir;
  const fs::path p = dir.write("empty.gml", "");
  expect_input_error([&] { read_citygml(p, {}); }, p.string(), "empty");
  const fs::path blank = dir.write("blank.gml", "  \n\n ");
  expect_input_error([&] { read_citygml(blank, {}); }, blank.string(), "empty");
}

TEST(CityGmlReader, MissingFile) {
  const fs::path p = kData / "does_not_exist.gml";
  expect_input_error([&] { read_citygml(p, {}); }, p.string(), "not found");
}

TEST(CityGmlReader, TruncatedFile) {
  TempDir dir;
  const std::string text = slurp(kCities / "berlin" / "kreuzberg_3910_5817.gml");
  const fs::path p = dir.write("half.gml", text.substr(0, text.size() / 2));
  // The first half ends inside the document, so the error is at or just after its last line.
  const std::size_t lines = count_occurrences(text.substr(0, text.size() / 2), "\n");
  try {
    read_citygml(p, {});
    ADD_FAILURE() << "truncated file accepted";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind(p.string(), 0), 0u) << what;
    const auto at = what.find("line ");
    ASSERT_NE(at, std::string::npos) << what;
    const long line = std::stol(what.substr(at + 5));
    EXPECT_GE(line, static_cast<long>(lines)) << what;
    EXPECT_LE(line, static_cast<long>(lines) + 1) << what;
  }
}

TEST(CityGmlReader, MalformedXmlGivesLine) {
  TempDir dir;
  const fs::path p =
      dir.write("bad.gml",
                "<?xml version=\"1.0\"?>\n"
                "<core:CityModel xmlns:core=\"http://www.opengis.net/citygml/2.0\">\n"
                "  <core:cityObjectMember>\n"
                "  </core:cityObjectMembr>\n"
                "</core:CityModel>\n");
  expect_input_error([&] { read_citygml(p, {}); }, p.string(), "line 4");
}

TEST(CityGmlReader, WrongKindOfFile) {
  const fs::path json = kCities / "delft" / "delft.city.json";
  expect_input_error([&] { read_citygml(json, {}); }, json.string(), "not an XML file");
  TempDir dir;
  const fs::path other = dir.write("other.xml", "<?xml version=\"1.0\"?>\n<svg><g/></svg>\n");
  expect_input_error([&] { read_citygml(other, {}); }, other.string(), "not a CityGML file");
}

TEST(CityGmlReader, NoBuildings) {
  TempDir dir;
  const fs::path p = dir.write("empty_model.gml",
                               "<?xml version=\"1.0\"?>\n"
                               "<core:CityModel xmlns:core=\"http://www.opengis.net/citygml/2.0\"\n"
                               "    xmlns:gml=\"http://www.opengis.net/gml\">\n"
                               "  <gml:name>nothing here</gml:name>\n"
                               "</core:CityModel>\n");
  expect_input_error([&] { read_citygml(p, {}); }, p.string(), "no buildings found");
}

}  // namespace
