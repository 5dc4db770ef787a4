// OpenStreetMap importer: building counts against independent scans of the files, heights
// from tags against hand-computed values, and closed, outward-oriented prisms checked by CGAL.
#include "helio/mapping/errors.hpp"
#include "helio/mapping/importers.hpp"
#include "helio/mapping/units.hpp"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/measure.h>
#include <CGAL/Polygon_mesh_processing/orientation.h>
#include <CGAL/Surface_mesh.h>
#include <gtest/gtest.h>
#include <osmium/handler.hpp>
#include <osmium/io/pbf_input.hpp>
#include <osmium/visitor.hpp>

#include <unistd.h>

#include <cctype>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string_view>

namespace {

namespace fs = std::filesystem;
namespace PMP = CGAL::Polygon_mesh_processing;
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Mesh = CGAL::Surface_mesh<Kernel::Point_3>;
using helio::deg_to_rad;
using helio::mapping::Building;
using helio::mapping::ImportOptions;
using helio::mapping::read_osm;

const fs::path kAssets = HELIO_ASSETS_DIR;
const fs::path kData = HELIO_TEST_DATA_DIR;
constexpr double kEarthRadiusM = 6371000.0;

/// Linear local map (equirectangular about lon0/lat0): x = R cos(lat0) dlon, y = R dlat.
/// Being linear it scales every area by the same factor kx * ky, which the tests use.
struct LocalMap {
  double lon0, lat0;
  double kx() const { return kEarthRadiusM * std::cos(deg_to_rad(lat0)) * deg_to_rad(1); }
  double ky() const { return kEarthRadiusM * deg_to_rad(1); }
};

/// The building as a CGAL surface mesh in local metres; empty mesh if a face is rejected as
/// non-manifold (add_face returns null).
Mesh to_mesh(const Building& b, const LocalMap& m, bool* manifold) {
  Mesh mesh;
  std::vector<Mesh::Vertex_index> v;
  for (const auto& p : b.vertices) {
    v.push_back(mesh.add_vertex(
        Kernel::Point_3((p.x() - m.lon0) * m.kx(), (p.y() - m.lat0) * m.ky(), p.z())));
  }
  *manifold = true;
  for (const auto& t : b.triangles) {
    if (mesh.add_face(v[t[0]], v[t[1]], v[t[2]]) == Mesh::null_face()) *manifold = false;
  }
  return mesh;
}

/// Checks that `b` is a closed, outward-oriented 2-manifold; returns its volume in m^3.
double check_solid(const Building& b, bool full_check = true) {
  bool manifold = false;
  const LocalMap m{b.vertices.at(0).x(), b.vertices.at(0).y()};
  const Mesh mesh = to_mesh(b, m, &manifold);
  EXPECT_TRUE(manifold) << b.id;
  EXPECT_TRUE(CGAL::is_closed(mesh)) << b.id;
  if (!manifold || !CGAL::is_closed(mesh)) return 0;
  if (full_check) {
    EXPECT_TRUE(PMP::does_bound_a_volume(mesh)) << b.id;
    EXPECT_TRUE(PMP::is_outward_oriented(mesh)) << b.id;
  }
  const double volume = PMP::volume(mesh);
  EXPECT_GT(volume, 0) << b.id << ": faces must point outwards";
  return volume;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// Independent truth: scans OSM XML text for <way> elements and their tags and node refs.
struct XmlWay {
  std::string id;
  std::map<std::string, std::string> tags;
  std::vector<std::string> refs;
};
/// Value of attribute `name` inside the element text `elem` ("" if absent).
std::string attribute(std::string_view elem, std::string_view name) {
  for (std::size_t pos = 0; (pos = elem.find(name, pos)) != std::string_view::npos; ++pos) {
    const std::size_t eq = pos + name.size();
    if (pos == 0 || !std::isspace(static_cast<unsigned char>(elem[pos - 1])) ||
        eq + 1 >= elem.size() || elem[eq] != '=') {
      continue;
    }
    const char quote = elem[eq + 1];
    const std::size_t end = elem.find(quote, eq + 2);
    return std::string(elem.substr(eq + 2, end - eq - 2));
  }
  return {};
}

/// Calls f(element text) for each element "<name ...>" (up to its closing '>').
template <typename F>
void for_each_element(std::string_view text, std::string_view name, F f) {
  const std::string open = "<" + std::string(name);
  for (std::size_t pos = 0; (pos = text.find(open, pos)) != std::string_view::npos;) {
    const std::size_t after = pos + open.size();
    if (after < text.size() && std::isspace(static_cast<unsigned char>(text[after]))) {
      const std::size_t end = text.find('>', after);
      f(text.substr(pos, end + 1 - pos));
    }
    pos = after;
  }
}

std::vector<XmlWay> scan_ways(const std::string& xml) {
  std::vector<XmlWay> ways;
  const std::string_view text(xml);
  for (std::size_t pos = 0; (pos = text.find("<way ", pos)) != std::string_view::npos;) {
    const std::size_t end = text.find("</way>", pos);
    const std::string_view body = text.substr(pos, end - pos);
    XmlWay w;
    w.id = attribute(body.substr(0, body.find('>')), "id");
    for_each_element(body, "tag",
                     [&](std::string_view e) { w.tags[attribute(e, "k")] = attribute(e, "v"); });
    for_each_element(body, "nd",
                     [&](std::string_view e) { w.refs.push_back(attribute(e, "ref")); });
    ways.push_back(std::move(w));
    pos = end;
  }
  return ways;
}
bool is_building_way(const XmlWay& w) {
  return (w.tags.count("building") && w.tags.at("building") != "no") ||
         (w.tags.count("building:part") && w.tags.at("building:part") != "no");
}
/// Closed ring with at least three distinct nodes.
bool is_closed_ring(const XmlWay& w) {
  const std::set<std::string> distinct(w.refs.begin(), w.refs.end());
  return w.refs.size() >= 4 && w.refs.front() == w.refs.back() && distinct.size() >= 3;
}

/// Node id -> (lon, lat), scanned from the XML text.
std::map<std::string, std::pair<double, double>> scan_nodes(const std::string& xml) {
  std::map<std::string, std::pair<double, double>> nodes;
  for_each_element(xml, "node", [&](std::string_view e) {
    nodes[attribute(e, "id")] = {std::stod(attribute(e, "lon")), std::stod(attribute(e, "lat"))};
  });
  return nodes;
}

/// A simple polygon: closed ring whose non-adjacent edges do not touch (exact predicates,
/// brute force over all edge pairs).
bool is_simple_ring(const XmlWay& w,
                    const std::map<std::string, std::pair<double, double>>& nodes) {
  if (!is_closed_ring(w)) return false;
  std::vector<Kernel::Point_2> p;
  for (std::size_t i = 0; i + 1 < w.refs.size(); ++i) {
    const auto& [lon, lat] = nodes.at(w.refs[i]);
    p.emplace_back(lon, lat);
  }
  const std::size_t n = p.size();
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = i + 1; j < n; ++j) {
      if (j == i + 1 || (i == 0 && j == n - 1)) continue;  // adjacent edges share a vertex
      const Kernel::Segment_2 a(p[i], p[(i + 1) % n]), b(p[j], p[(j + 1) % n]);
      if (CGAL::do_intersect(a, b)) return false;
    }
  }
  return true;
}

std::size_t count_prefix(const helio::mapping::SourceModel& m, char prefix) {
  std::size_t n = 0;
  for (const auto& b : m.buildings) n += (!b.id.empty() && b.id[0] == prefix) ? 1 : 0;
  return n;
}

const Building* find(const helio::mapping::SourceModel& m, const std::string& id) {
  for (const auto& b : m.buildings) {
    if (b.id == id) return &b;
  }
  return nullptr;
}

std::pair<double, double> z_range(const Building& b) {
  double lo = INFINITY, hi = -INFINITY;
  for (const auto& v : b.vertices) {
    lo = std::min(lo, v.z());
    hi = std::max(hi, v.z());
  }
  return {lo, hi};
}

bool has_warning_with(const helio::mapping::SourceModel& m, const std::string& needle) {
  for (const auto& w : m.warnings) {
    if (w.find(needle) != std::string::npos) return true;
  }
  return false;
}

TEST(OsmReader, TokyoNegativeUnsortedIdsAllBuildingWays) {
  const fs::path file = kAssets / "cities/tokyo/53392589_ota_buildings.osm";
  const auto ways = scan_ways(slurp(file));
  std::size_t expected = 0;
  for (const auto& w : ways) expected += is_building_way(w) ? 1 : 0;
  ASSERT_EQ(expected, 2249u);  // PROVENANCE.md: 2,249 building ways

  const auto model = read_osm(file, ImportOptions{});
  EXPECT_EQ(model.crs, "OGC:CRS84");
  EXPECT_EQ(model.format, "OSM XML");
  EXPECT_EQ(count_prefix(model, 'w'), expected);
  // Three type=multipolygon relations with building=yes (counted with grep in the file).
  EXPECT_EQ(count_prefix(model, 'r'), 3u);
  std::size_t i = 0;
  for (const auto& b : model.buildings) {
    // Vertices are (lon, lat, z): Ota ward lies near 139.7 E, 35.6 N.
    for (const auto& v : b.vertices) {
      ASSERT_NEAR(v.x(), 139.74, 0.1) << b.id;
      ASSERT_NEAR(v.y(), 35.57, 0.1) << b.id;
    }
    // All closed and outward; the self-intersection test on every 10th (keeps the suite fast).
    check_solid(b, /*full_check=*/i++ % 10 == 0 || b.id[0] == 'r');
  }
  // way -22461 has height=8.5: the top of its prism is at 8.5 m, its base at 0.
  const Building* w = find(model, "w-22461");
  ASSERT_NE(w, nullptr);
  EXPECT_DOUBLE_EQ(w->height_m, 8.5);
  EXPECT_EQ(z_range(*w), std::make_pair(0.0, 8.5));
  // Parts of type=building relation -95421 get its outline way -148748 as parent.
  const Building* part = find(model, "w-95442");
  ASSERT_NE(part, nullptr);
  EXPECT_EQ(part->parent_id, "w-148748");
}

TEST(OsmReader, MunichLevelsGiveStoreyHeights) {
  const fs::path file = kAssets / "cities/munich/munich_10.068_48.135_10.071_48.137.osm";
  const std::string xml = slurp(file);
  const auto ways = scan_ways(xml);
  const auto nodes = scan_nodes(xml);
  std::size_t building_ways = 0, valid = 0, with_levels = 0;
  for (const auto& w : ways) {
    if (!is_building_way(w)) continue;
    ++building_ways;
    valid += is_simple_ring(w, nodes) ? 1 : 0;
    with_levels += w.tags.count("building:levels");
  }
  ASSERT_EQ(building_ways, 33u);
  ASSERT_EQ(with_levels, 10u);

  ImportOptions options;
  options.storey_height_m = 3.0;
  const auto model = read_osm(file, options);
  EXPECT_EQ(count_prefix(model, 'w'), valid);
  std::size_t checked = 0;
  for (const auto& w : ways) {
    if (!is_building_way(w)) continue;
    const Building* b = find(model, "w" + w.id);
    if (!is_simple_ring(w, nodes)) {
      EXPECT_EQ(b, nullptr);
      EXPECT_TRUE(has_warning_with(model, "w" + w.id)) << "no warning for way " << w.id;
      continue;
    }
    ASSERT_NE(b, nullptr) << w.id;
    check_solid(*b);
    if (w.tags.count("building:levels") && !w.tags.count("height")) {
      const double levels = std::stod(w.tags.at("building:levels"));
      EXPECT_DOUBLE_EQ(b->height_m, levels * 3.0) << w.id;
      EXPECT_DOUBLE_EQ(z_range(*b).second, levels * 3.0) << w.id;
      EXPECT_EQ(b->storeys, static_cast<int>(levels));
      ++checked;
    } else if (!w.tags.count("height")) {
      EXPECT_DOUBLE_EQ(b->height_m, options.default_height_m) << w.id;
    }
  }
  // Of the 10 ways with levels, two are invalid (found by hand): way 275490779 has a single
  // node (clipped by the extract) and way 275490781 is self-intersecting (its closing edge
  // crosses the edge 5024186243-5024186242). The other 8 are imported and checked.
  EXPECT_EQ(checked, 8u);
  EXPECT_EQ(valid, 31u);
  // The Berlin relation in the file lacks its member ways: reported, not imported.
  EXPECT_EQ(count_prefix(model, 'r'), 0u);
}

TEST(OsmReader, MonacoPbfBuildingWays) {
  const fs::path file = kAssets / "cities/monaco/monaco.osm.pbf";
  // Independent count with a plain osmium reader: ways tagged building/building:part.
  struct Count : osmium::handler::Handler {
    std::size_t building_ways = 0, valid = 0;
    void way(const osmium::Way& w) {
      const char* b = w.tags()["building"];
      const char* p = w.tags()["building:part"];
      if ((b && std::string(b) != "no") || (p && std::string(p) != "no")) {
        ++building_ways;
        std::set<osmium::object_id_type> distinct;
        for (const auto& n : w.nodes()) distinct.insert(n.ref());
        valid += (w.nodes().size() >= 4 && w.nodes().front().ref() == w.nodes().back().ref() &&
                  distinct.size() >= 3)
                     ? 1
                     : 0;
      }
    }
  } count;
  osmium::io::Reader reader{file.string(), osmium::osm_entity_bits::way};
  osmium::apply(reader, count);
  reader.close();
  ASSERT_EQ(count.building_ways, 23370u);  // PROVENANCE.md

  const auto model = read_osm(file, ImportOptions{});
  EXPECT_EQ(model.format, "OSM PBF");
  const std::size_t w = count_prefix(model, 'w');
  // Every closed ring that is not self-intersecting is imported; the others are warned about.
  EXPECT_LE(w, count.valid);
  EXPECT_GE(w, count.valid - count.valid / 200);  // at most 0.5 % invalid rings
  std::size_t warned_ways = 0;
  for (const auto& msg : model.warnings) {
    warned_ways += msg.find("building way is not a valid closed polygon") != std::string::npos;
  }
  EXPECT_EQ(w + warned_ways, count.building_ways);
  std::size_t checked = 0;
  for (const auto& b : model.buildings) {
    if (checked++ % 50 == 0) check_solid(b, /*full_check=*/false);  // a sample: keep it fast
  }
}

TEST(OsmReader, HeightsFromTags) {
  const auto model = read_osm(kData / "osm/heights.osm", ImportOptions{});
  struct Case {
    const char* id;
    double base, top;
  };
  // Hand-computed from the tags written in heights.osm (storey 3 m, default 10 m).
  const Case cases[] = {
      {"w1", 0, 12},           {"w2", 0, 40 * 0.3048}, {"w3", 0, 4 * 3.0},
      {"w4", 5, 20},           {"w5", 0, 10},          {"w6", 0, 2 * 3.0},
      {"w7", 0, 10},           {"w8", 0, 12.5},        {"w9", 0, 9},
      {"w10", 0, 10},          {"w11", 0, 7},          {"w15", 2 * 3.0, 5 * 3.0},
      {"w16", 0, 30 * 0.3048}, {"w17", 0, 10},
  };
  for (const auto& c : cases) {
    const Building* b = find(model, c.id);
    ASSERT_NE(b, nullptr) << c.id;
    const auto [lo, hi] = z_range(*b);
    EXPECT_NEAR(lo, c.base, 1e-12) << c.id;
    EXPECT_NEAR(hi, c.top, 1e-12) << c.id;
    EXPECT_NEAR(b->height_m, c.top, 1e-12) << c.id;
    // A square of 1e-4 degrees: 8 vertices, 8 wall + 2 x 2 cap triangles.
    EXPECT_EQ(b->vertices.size(), 8u) << c.id;
    EXPECT_EQ(b->triangles.size(), 12u) << c.id;
    check_solid(*b);
  }
  EXPECT_EQ(find(model, "w3")->storeys, 4);
  EXPECT_EQ(find(model, "w1")->storeys, -1);
  EXPECT_EQ(find(model, "w12"), nullptr);  // building=no
  EXPECT_EQ(find(model, "w13"), nullptr);  // not a building
  EXPECT_EQ(find(model, "w14"), nullptr);  // degenerate
  EXPECT_EQ(model.buildings.size(), std::size(cases));
  for (const char* bad : {"w6: bad height='abc'", "w7: bad height='-5'", "w9: bad height='NaN'",
                          "w10: bad height='2000'", "w14", "w17: height 0 m"}) {
    EXPECT_TRUE(has_warning_with(model, bad)) << bad;
  }
  // Another storey height changes the levels-based heights only.
  ImportOptions tall;
  tall.storey_height_m = 4.0;
  tall.default_height_m = 7.0;
  const auto model2 = read_osm(kData / "osm/heights.osm", tall);
  EXPECT_DOUBLE_EQ(find(model2, "w3")->height_m, 16.0);
  EXPECT_DOUBLE_EQ(find(model2, "w5")->height_m, 7.0);
  EXPECT_DOUBLE_EQ(find(model2, "w1")->height_m, 12.0);
}

TEST(OsmReader, MultipolygonWithHoleVolume) {
  const auto model = read_osm(kData / "osm/multipolygon.osm", ImportOptions{});
  ASSERT_EQ(model.buildings.size(), 1u);
  const Building& b = model.buildings[0];
  EXPECT_EQ(b.id, "r-1");
  // Outer square 0.001 deg x 0.001 deg, hole 0.0004 x 0.0004 deg, height 10 m. Under the
  // linear map of check_solid (origin at a vertex; kx, ky metres per degree) the volume is
  // (0.001^2 - 0.0004^2) * kx * ky * 10 = 8.4e-7 * kx * ky * 10.
  const LocalMap m{b.vertices.at(0).x(), b.vertices.at(0).y()};
  const double expected = (1e-6 - 1.6e-7) * m.kx() * m.ky() * 10.0;
  const double volume = check_solid(b);
  EXPECT_NEAR(volume, expected, expected * 1e-6);
  // 16 vertices (8 footprint points x 2), walls 8 x 2 triangles, caps: a square annulus has
  // 8 points and one hole, so 8 + 2*1 - 2 = 8 triangles per cap.
  EXPECT_EQ(b.vertices.size(), 16u);
  EXPECT_EQ(b.triangles.size(), 16u + 16u);
}

TEST(OsmReader, BadInput) {
  const fs::path tmp = fs::temp_directory_path() / ("helio_osm_test_" + std::to_string(::getpid()));
  fs::create_directories(tmp);
  auto write = [&](const std::string& name, const std::string& bytes) {
    std::ofstream(tmp / name, std::ios::binary) << bytes;
    return tmp / name;
  };
  auto expect_input_error = [](const fs::path& p, const std::string& needle) {
    try {
      read_osm(p, ImportOptions{});
      ADD_FAILURE() << p << ": no exception";
    } catch (const helio::InputError& e) {
      EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_input_error(write("empty.osm", ""), "file is empty");
  expect_input_error(write("empty.pbf", ""), "file is empty");
  const std::string munich =
      slurp(kAssets / "cities/munich/munich_10.068_48.135_10.071_48.137.osm");
  expect_input_error(write("truncated.osm", munich.substr(0, munich.size() / 2)), "");
  const std::string monaco = slurp(kAssets / "cities/monaco/monaco.osm.pbf");
  expect_input_error(write("truncated.osm.pbf", monaco.substr(0, monaco.size() / 2)), "");
  expect_input_error(write("garbage.pbf", std::string(1000, 'x')), "");
  expect_input_error(tmp / "missing.osm", "cannot read");
  fs::remove_all(tmp);
}

}  // namespace
