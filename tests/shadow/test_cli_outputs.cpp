// `helio shadow-volumes`, `helio atlas` and `helio sunhours` run as a user runs them, on a small
// crafted city imported with `helio import`, and their output files checked against truth
// computed here: the glTF read back with assimp (not our writer), closedness checked edge by
// edge, a hand volume; the atlas against the exact point test; the sun hours against the
// sunlit slots counted from the atlas API.
#include "helio/mapping/bundle.hpp"
#include "helio/shadow/atlas.hpp"
#include "helio/shadow/exact_shadow.hpp"
#include "helio/shadow/sun.hpp"
#include "helio/shadow/time.hpp"
#include "support/cli.hpp"
#include "support/files.hpp"

#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <gtest/gtest.h>
#include <assimp/Importer.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
using helio::shadow::Light;

using helio::test::CliRun;
using helio::test::run_cli;

/// A footprint polygon (counter-clockwise, metres from the city's corner) extruded to a height.
struct Prism {
  std::string id;
  std::vector<std::array<double, 2>> footprint;
  double height_m;
};

// Three buildings on flat ground, close enough to shade each other: a box, an L and a tower.
const std::vector<Prism> kCity{
    {"box", {{0, 0}, {12, 0}, {12, 10}, {0, 10}}, 15.0},
    {"ell", {{25, 0}, {45, 0}, {45, 8}, {33, 8}, {33, 20}, {25, 20}}, 9.0},
    {"tower", {{5, 25}, {11, 25}, {11, 31}, {5, 31}}, 25.0},
};

/// The city as CityJSON 2.0 in the Dutch RD New + NAP CRS (EPSG:7415), near Delft: one LoD2
/// solid per building, vertices in centimetres through the transform.
std::string city_json() {
  nlohmann::json vertices = nlohmann::json::array(), objects = nlohmann::json::object();
  for (const Prism& b : kCity) {
    const auto n = b.footprint.size();
    const std::size_t base = vertices.size();
    for (double z : {0.0, b.height_m})
      for (const auto& p : b.footprint)
        vertices.push_back(
            {std::lround(p[0] * 100), std::lround(p[1] * 100), std::lround(z * 100)});
    nlohmann::json shell = nlohmann::json::array(), bottom = nlohmann::json::array(),
                   top = nlohmann::json::array();
    for (std::size_t i = 0; i < n; ++i) {
      bottom.push_back(base + n - 1 - i);  // seen from below: clockwise from above
      top.push_back(base + n + i);
      const std::size_t j = (i + 1) % n;
      const nlohmann::json ring = {base + i, base + j, base + n + j, base + n + i};
      shell.push_back(nlohmann::json::array({ring}));
    }
    shell.push_back(nlohmann::json::array({bottom}));
    shell.push_back(nlohmann::json::array({top}));
    nlohmann::json solid = nlohmann::json::object();
    solid["type"] = "Solid";
    solid["lod"] = "2.2";
    solid["boundaries"] = nlohmann::json::array({shell});
    nlohmann::json building = nlohmann::json::object();
    building["type"] = "Building";
    building["geometry"] = nlohmann::json::array({solid});
    objects[b.id] = building;
  }
  nlohmann::json city = {
      {"type", "CityJSON"},
      {"version", "2.0"},
      {"transform", {{"scale", {0.01, 0.01, 0.01}}, {"translate", {85000.0, 447000.0, 0.0}}}},
      {"metadata", {{"referenceSystem", "https://www.opengis.net/def/crs/EPSG/0/7415"}}},
      {"CityObjects", objects},
      {"vertices", vertices}};
  return city.dump();
}

class CliOutputs : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // A fresh folder per process: ctest -j runs the tests of this suite in parallel processes.
    dir_ = helio::test::make_temp_dir("helio_cli_outputs_");
    std::ofstream(dir_ / "city.city.json") << city_json();
    const CliRun r = run_cli("import " + (dir_ / "city.city.json").string() +
                             " --resolution 1 --out " + bundle_dir().string());
    ASSERT_EQ(r.exit_code, 0) << r.output;
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  static fs::path bundle_dir() { return dir_ / "bundle"; }
  static helio::mapping::CityBundle bundle() { return helio::mapping::load_bundle(bundle_dir()); }

  static fs::path dir_;
};
fs::path CliOutputs::dir_;

/// A scene mesh read back by assimp, vertices as indexed in the file (a volume that touches
/// itself repeats its vertices where it touches, so welding by position would not be closed).
struct ReadMesh {
  std::string name;
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<unsigned, 3>> triangles;
};

std::vector<ReadMesh> read_scene(const fs::path& file) {
  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFile(file.string(), aiProcess_Triangulate);
  EXPECT_NE(scene, nullptr) << importer.GetErrorString();
  std::vector<ReadMesh> out;
  if (!scene) return out;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* mesh = scene->mMeshes[m];
    ReadMesh r;
    r.name = mesh->mName.C_Str();
    for (unsigned v = 0; v < mesh->mNumVertices; ++v)
      r.vertices.emplace_back(mesh->mVertices[v].x, mesh->mVertices[v].y, mesh->mVertices[v].z);
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
      EXPECT_EQ(mesh->mFaces[f].mNumIndices, 3u);
      if (mesh->mFaces[f].mNumIndices == 3)
        r.triangles.push_back({mesh->mFaces[f].mIndices[0], mesh->mFaces[f].mIndices[1],
                               mesh->mFaces[f].mIndices[2]});
    }
    out.push_back(std::move(r));
  }
  return out;
}

/// Closed and consistently oriented, with vertices welded by position: every directed edge
/// occurs as often as its reverse (once each on a 2-manifold; twice each where a volume touches
/// itself along an edge), so the surface has no border.
bool closed_and_oriented(const ReadMesh& m) {
  std::map<std::array<double, 3>, unsigned> weld;
  std::vector<unsigned> id(m.vertices.size());
  for (std::size_t i = 0; i < m.vertices.size(); ++i) {
    const auto& v = m.vertices[i];
    id[i] =
        weld.try_emplace({v.x(), v.y(), v.z()}, static_cast<unsigned>(weld.size())).first->second;
  }
  std::map<std::pair<unsigned, unsigned>, int> directed;
  for (const auto& t : m.triangles)
    for (int e = 0; e < 3; ++e) ++directed[{id[t[e]], id[t[(e + 1) % 3]]}];
  for (const auto& [edge, count] : directed) {
    const auto back = directed.find({edge.second, edge.first});
    if (back == directed.end() || back->second != count) return false;
  }
  return !m.triangles.empty();
}

/// Enclosed volume by the divergence theorem, m^3.
double enclosed_volume(const ReadMesh& m) {
  double six = 0;
  for (const auto& t : m.triangles)
    six += m.vertices[t[0]].dot(m.vertices[t[1]].cross(m.vertices[t[2]]));
  return six / 6;
}

// The scene holds one closed volume per building that has a face turned to the sun, and the
// box's volume is the hand value w H^2 cot(el) / 2 (w: its width across the sun's azimuth;
// tests/shadow/test_shadow_volume.cpp's header derives it).
TEST_F(CliOutputs, ShadowVolumesSceneReadBackIsOneClosedVolumePerSunFacingBuilding) {
  const std::string time = "2024-06-21T10:00:00Z";
  const fs::path out = dir_ / "shadows.glb";
  const CliRun r = run_cli("shadow-volumes " + bundle_dir().string() + " --time " + time +
                           " --quiet --out " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto b = bundle();
  const auto& o = b.metadata.origin;
  const auto sun =
      helio::shadow::sun_position(o.lat_deg, o.lon_deg, o.h_m, helio::shadow::parse_iso8601(time));
  const Eigen::Vector3d s = sun.direction_enu.normalized();
  ASSERT_GT(s.z(), 0.5);
  // Buildings with a triangle whose outward normal has n.s > 0 (the import orients solids
  // outward; all three are closed prisms).
  std::map<std::uint32_t, bool> sun_facing;
  for (std::size_t t = 0; t < b.mesh.triangles.size(); ++t) {
    const auto& tri = b.mesh.triangles[t];
    const Eigen::Vector3d n = (b.mesh.vertices[tri[1]] - b.mesh.vertices[tri[0]])
                                  .cross(b.mesh.vertices[tri[2]] - b.mesh.vertices[tri[0]]);
    sun_facing[b.mesh.triangle_building[t]] |= n.dot(s) > 0;
  }
  std::size_t expected = 0;
  for (const auto& [building, facing] : sun_facing) expected += facing ? 1 : 0;
  ASSERT_EQ(expected, kCity.size());

  const auto meshes = read_scene(out);
  EXPECT_EQ(meshes.size(), expected);
  bool box_seen = false;
  for (const ReadMesh& m : meshes) {
    SCOPED_TRACE(m.name);
    EXPECT_TRUE(closed_and_oriented(m));
    EXPECT_GT(enclosed_volume(m), 0.0);
    if (m.name.find("box") == std::string::npos) continue;
    box_seen = true;
    // The box as imported (RD New's grid north is not true north): its width across the sun's
    // azimuth from its vertices, its height above the ground (the mesh's lowest vertex).
    const Eigen::Vector2d across(s.y(), -s.x());
    double lo = INFINITY, hi = -INFINITY, top = -INFINITY, ground = INFINITY;
    for (const auto& v : b.mesh.vertices) ground = std::min(ground, v.z());
    for (std::size_t t = 0; t < b.mesh.triangles.size(); ++t) {
      if (b.buildings.at(b.mesh.triangle_building[t]).id.find("box") == std::string::npos) continue;
      for (auto i : b.mesh.triangles[t]) {
        const Eigen::Vector3d& v = b.mesh.vertices[i];
        const double d = across.normalized().dot(v.head<2>());
        lo = std::min(lo, d);
        hi = std::max(hi, d);
        top = std::max(top, v.z());
      }
    }
    const double height = top - ground, el = std::asin(s.z());
    // glTF stores float32 positions: about 4e-6 m at 50 m, 1e-5 of the volume.
    const double hand = (hi - lo) * height * height / std::tan(el) / 2;
    EXPECT_NEAR(enclosed_volume(m), hand, 1e-5 * hand);
  }
  EXPECT_TRUE(box_seen);
}

// The atlas file: `helio info --json` verifies it and describes the grid that Atlas::open
// reads; at every slot, cells at random are shaded exactly when the exact point test
// (ExactShadow) says so at their centres, for the sun computed here at the slot's time.
TEST_F(CliOutputs, AtlasFileMatchesTheExactPointTestAtItsSlots) {
  const fs::path out = dir_ / "city.atlas";
  const CliRun r =
      run_cli("atlas " + bundle_dir().string() +
              " --start 2024-06-21T04:00Z --end 2024-06-21T18:00Z --step 2h --out " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const CliRun info = run_cli("info " + out.string() + " --json");
  ASSERT_EQ(info.exit_code, 0) << info.output;
  const nlohmann::json j = nlohmann::json::parse(info.out);
  const auto atlas = helio::shadow::Atlas::open(out);
  const auto& g = atlas.grid();
  EXPECT_EQ(j.at("nx").get<std::uint32_t>(), g.nx);
  EXPECT_EQ(j.at("ny").get<std::uint32_t>(), g.ny);
  EXPECT_EQ(j.at("nz").get<std::uint32_t>(), g.nz);
  EXPECT_EQ(j.at("sha256").get<std::string>().size(), 64u);
  EXPECT_EQ(j.at("file_bytes").get<std::size_t>(), fs::file_size(out));
  ASSERT_EQ(j.at("slots").size(), atlas.slot_count());
  ASSERT_EQ(atlas.slot_count(), 8u);  // 04:00 .. 18:00Z every 2 h, all in daylight in June

  const auto b = bundle();
  const helio::shadow::ExactShadow exact(b.mesh);
  const auto& o = b.metadata.origin;
  std::mt19937 rng(7);
  std::uniform_int_distribution<std::uint32_t> ix(0, g.nx - 1), iy(0, g.ny - 1), iz(0, g.nz - 1);
  int shaded = 0, mismatches = 0;
  for (std::size_t i = 0; i < atlas.slot_count(); ++i) {
    const helio::shadow::UtcTime t{helio::shadow::parse_iso8601("2024-06-21T04:00Z").unix_s +
                                   2 * 3600.0 * static_cast<double>(i)};
    EXPECT_EQ(atlas.slot(i).time.unix_s, t.unix_s);
    const auto sun = helio::shadow::sun_position(o.lat_deg, o.lon_deg, o.h_m, t);
    for (int n = 0; n < 2000; ++n) {
      const Eigen::Vector3d p = g.cell_centre(ix(rng), iy(rng), iz(rng));
      const bool truth = exact.shaded(p, sun.direction_enu);
      shaded += truth;
      if ((atlas.lookup(p, i) == Light::kShaded) != truth && ++mismatches < 5)
        ADD_FAILURE() << "slot " << i << " point " << p.transpose() << " exact " << truth;
    }
  }
  EXPECT_EQ(mismatches, 0);
  EXPECT_GT(shaded, 100) << "too few shaded samples to mean anything";
}

/// Width and height from a PNG's IHDR chunk (bytes 16..23, big-endian), read here.
std::array<std::uint32_t, 2> png_size(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::array<unsigned char, 24> h{};
  in.read(reinterpret_cast<char*>(h.data()), h.size());
  EXPECT_TRUE(in);
  EXPECT_EQ(std::string(reinterpret_cast<char*>(h.data()) + 1, 3), "PNG");
  EXPECT_EQ(std::string(reinterpret_cast<char*>(h.data()) + 12, 4), "IHDR");
  auto be32 = [&](int at) {
    return std::uint32_t{h[at]} << 24 | std::uint32_t{h[at + 1]} << 16 |
           std::uint32_t{h[at + 2]} << 8 | h[at + 3];
  };
  return {be32(16), be32(20)};
}

// sunhours: the PNG is a figure of docs/atlas.md's width, and each
// CSV value is the number of daylight samples in which the cell is sunlit times the step,
// counted here from an atlas built with the atlas API for the same samples and cell layer.
TEST_F(CliOutputs, SunhoursPngAndCsvMatchTheAtlasSlotsSunlitAtEachCell) {
  const fs::path png = dir_ / "sun.png", csv = dir_ / "sun.csv";
  const double height = 1.5, step = 3600;
  const CliRun r = run_cli("sunhours " + bundle_dir().string() +
                           " --date 2024-06-21 --height 1.5 --step 1h --out " + png.string() +
                           " --csv " + csv.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;

  const auto b = bundle();
  const auto& meta = b.metadata;
  // The samples: the middle of each hour of the local mean solar day at the origin.
  const double day0 = helio::shadow::parse_iso8601("2024-06-21T00:00Z").unix_s -
                      meta.origin.lon_deg / 15.0 * 3600.0;
  std::vector<helio::shadow::AtlasSlot> slots;
  for (double t = day0 + step / 2; t < day0 + 86400; t += step) {
    const auto sun = helio::shadow::sun_position(meta.origin.lat_deg, meta.origin.lon_deg,
                                                 meta.origin.h_m, helio::shadow::UtcTime{t});
    if (sun.direction_enu.z() > 0) slots.push_back({helio::shadow::UtcTime{t}, sun.direction_enu});
  }
  ASSERT_GT(slots.size(), 12u);  // a June day in the Netherlands
  helio::shadow::AtlasGridOptions opt;
  opt.resolution_m = 1.0;
  opt.z0_m = meta.bbox.min().z() + height - 0.5;  // one layer of cells centred at the height
  opt.top_m = 1.0;
  const auto data =
      helio::shadow::build_atlas(b.mesh, meta.bundle_id, meta.origin, meta.bbox, slots, opt, step);
  const auto& g = data.grid;
  ASSERT_EQ(g.nz, 1u);

  const auto [w, h] = png_size(png);
  EXPECT_EQ(w, 1600u);  // docs/atlas.md: the figure is 1600 px wide
  EXPECT_GT(h, 0u);

  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "x_m,y_m,hours");
  std::size_t rows = 0, partly = 0;
  for (std::uint32_t iy = 0; iy < g.ny; ++iy) {
    for (std::uint32_t ix = 0; ix < g.nx; ++ix) {
      ASSERT_TRUE(std::getline(in, line));
      double x, y, hours;
      char c1, c2;
      std::istringstream(line) >> x >> c1 >> y >> c2 >> hours;
      const Eigen::Vector3d centre = g.cell_centre(ix, iy, 0);
      EXPECT_NEAR(x, centre.x(), 5e-4);
      EXPECT_NEAR(y, centre.y(), 5e-4);
      std::size_t sunlit = 0;
      for (const auto& shadow : data.shadows)
        sunlit += shadow.column(std::size_t{iy} * g.nx + ix).empty() ? 1 : 0;
      EXPECT_NEAR(hours, sunlit * step / 3600.0, 5e-5) << "cell " << ix << ", " << iy;
      partly += sunlit > 0 && sunlit < slots.size();
      ++rows;
    }
  }
  EXPECT_FALSE(std::getline(in, line)) << "more rows than cells";
  EXPECT_EQ(rows, g.columns());
  EXPECT_GT(partly, 50u) << "the buildings must shade some cells for some hours";
}

// sunhours in a polar night: a box in Longyearbyen (78.2 N) on 21 December never sees the sun
// (ERFA puts the noon sun there 11.4 degrees below the horizon), so there is nothing to map:
// refused with the date and the place named, and no PNG is written.
TEST(SunhoursPolarNight, ADateWhenTheSunNeverRisesIsRefusedWritingNothing) {
  const helio::test::TempDir dir("helio_polar_");
  helio::test::write_box_obj(dir.path() / "box.obj");
  const auto bundle = dir.path() / "polar";
  const CliRun imported =
      run_cli("import '" + (dir.path() / "box.obj").string() +
              "' --origin 78.22,15.65 --resolution 2 --out '" + bundle.string() + "'");
  ASSERT_EQ(imported.exit_code, 0) << imported.output;
  const auto noon = helio::shadow::sun_position(78.22, 15.65, 0,
                                                helio::shadow::parse_iso8601("2024-12-21T11:00Z"));
  ASSERT_LT(noon.direction_enu.z(), 0);  // the premise, from the ephemeris itself
  const auto png = dir.path() / "sun.png";
  const CliRun r = run_cli("sunhours '" + bundle.string() +
                           "' --date 2024-12-21 --height 2 --out '" + png.string() + "'");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("2024-12-21"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("does not rise"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(png));
}

}  // namespace
