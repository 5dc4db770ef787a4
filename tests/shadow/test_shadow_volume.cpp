// Shadow volumes checked against hand-computed volumes and a brute-force ray test.
//
// Hand volumes use horizontal cross-sections: at height z a prism building of height H shades,
// outside itself, its footprint swept horizontally by l(z) = (H - z) cot(elevation) away from
// the sun. For a convex footprint that adds l(z) * w (w = footprint width across the sun
// azimuth), so V = w H^2 cot(el) / 2.
#include "helio/shadow/shadow_volume.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/mapping/units.hpp"
#include "helio/shadow/sun.hpp"
#include "helio/shadow/time.hpp"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/connected_components.h>
#include <CGAL/Polygon_mesh_processing/measure.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/orientation.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Polygon_mesh_processing/repair_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Polygon_mesh_processing/triangulate_hole.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/boost/graph/helpers.h>
#include <gtest/gtest.h>

#include <array>
#include <chrono>
#include <cmath>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <thread>
#include <vector>

namespace {

using helio::deg_to_rad;
using helio::mapping::CityMesh;
using helio::shadow::ShadowVolume;
using helio::shadow::ShadowVolumeLocator;
using helio::shadow::ShadowVolumeOptions;
using helio::shadow::ShadowVolumeStatus;
using helio::shadow::VolumeSide;
using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Mesh = CGAL::Surface_mesh<K::Point_3>;
namespace PMP = CGAL::Polygon_mesh_processing;

using Polygon2 = std::vector<std::array<double, 2>>;  // counter-clockwise footprint
using Tri = std::array<int, 3>;                       // footprint triangulation (ccw)

/// Appends a vertical prism (footprint polygon x [z0, z0+h]) as building `index`; `floor`
/// false leaves out the ground surface, like LoD2 buildings whose mesh is open at the bottom.
void add_prism(CityMesh& mesh, std::uint32_t index, const Polygon2& poly,
               const std::vector<Tri>& tris, double h, bool floor = true, double z0 = 0) {
  const auto base = static_cast<std::uint32_t>(mesh.vertices.size());
  const auto n = static_cast<std::uint32_t>(poly.size());
  for (const auto& p : poly) mesh.vertices.emplace_back(p[0], p[1], z0);
  for (const auto& p : poly) mesh.vertices.emplace_back(p[0], p[1], z0 + h);
  auto add = [&](std::uint32_t a, std::uint32_t b, std::uint32_t c) {
    mesh.triangles.push_back({base + a, base + b, base + c});
    mesh.triangle_building.push_back(index);
  };
  for (const auto& t : tris) {
    auto a = static_cast<std::uint32_t>(t[0]), b = static_cast<std::uint32_t>(t[1]),
         c = static_cast<std::uint32_t>(t[2]);
    add(n + a, n + b, n + c);  // roof, facing up
    if (floor) add(a, c, b);   // floor, facing down
  }
  for (std::uint32_t i = 0; i < n; ++i) {  // walls, outward for a ccw footprint
    std::uint32_t j = (i + 1) % n;
    add(i, j, n + j);
    add(i, n + j, n + i);
  }
}

const Polygon2 kSquare{{0, 0}, {10, 0}, {10, 10}, {0, 10}};
const std::vector<Tri> kSquareTris{{0, 1, 2}, {0, 2, 3}};
// U open to the north: south bar [0,30]x[0,10], arms [0,10]x[10,20] and [20,30]x[10,20].
const Polygon2 kU{{0, 0}, {30, 0}, {30, 20}, {20, 20}, {20, 10}, {10, 10}, {10, 20}, {0, 20}};
const std::vector<Tri> kUTris{{0, 1, 4}, {1, 2, 3}, {1, 3, 4}, {0, 4, 5}, {0, 5, 6}, {0, 6, 7}};
// L: [0,20]x[0,8] and [0,8]x[8,20].
const Polygon2 kL{{0, 0}, {20, 0}, {20, 8}, {8, 8}, {8, 20}, {0, 20}};
const std::vector<Tri> kLTris{{0, 1, 2}, {0, 2, 3}, {0, 3, 4}, {0, 4, 5}};

Eigen::Vector3d sun_from(double azimuth_deg, double elevation_deg) {
  const double az = deg_to_rad(azimuth_deg), el = deg_to_rad(elevation_deg);
  return {std::sin(az) * std::cos(el), std::cos(az) * std::cos(el), std::sin(el)};
}

/// Independent checks with CGAL on the double mesh the caller receives.
void expect_valid(const ShadowVolume& v) {
  ASSERT_EQ(v.status, ShadowVolumeStatus::kOk) << v.problem;
  EXPECT_TRUE(v.valid());
  Mesh m = helio::shadow::to_surface_mesh<Mesh>(v);
  ASSERT_EQ(m.number_of_faces(), v.triangles.size()) << "non-manifold triangle rejected";
  EXPECT_TRUE(CGAL::is_closed(m));
  EXPECT_FALSE(PMP::does_self_intersect(m));
  EXPECT_TRUE(PMP::does_bound_a_volume(m));
  EXPECT_NEAR(PMP::volume(m), v.volume_m3, 1e-6 * std::max(1.0, v.volume_m3));
}

/// The building's triangles as CGAL triangles, straight from the CityMesh (no repair).
std::vector<K::Triangle_3> building_triangles(const CityMesh& mesh, std::uint32_t building) {
  std::vector<K::Triangle_3> out;
  auto point = [&](std::uint32_t v) {
    const Eigen::Vector3d& p = mesh.vertices[v];
    return K::Point_3(p.x(), p.y(), p.z());
  };
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
    if (mesh.triangle_building[t] == building)
      out.emplace_back(point(mesh.triangles[t][0]), point(mesh.triangles[t][1]),
                       point(mesh.triangles[t][2]));
  return out;
}

/// Brute force, independent of the construction: the segment p + t s, 0 <= t <= L, from a
/// point p at or above the ground meets one of the building's triangles (CGAL's exact
/// do_intersect). This is the exact point test's own definition of "the building shades p".
bool segment_hits_building(const CityMesh& mesh, std::uint32_t building, const Eigen::Vector3d& p,
                           const Eigen::Vector3d& s, double length, double ground) {
  if (p.z() < ground) return false;
  K::Segment_3 ray(
      K::Point_3(p.x(), p.y(), p.z()),
      K::Point_3(p.x() + length * s.x(), p.y() + length * s.y(), p.z() + length * s.z()));
  for (const auto& tri : building_triangles(mesh, building))
    if (CGAL::do_intersect(ray, tri)) return true;
  return false;
}

/// Inside the building: odd number of crossings of an upward ray (the open floor of a
/// LoD2-like mesh is never crossed going up).
bool inside_building(const CityMesh& mesh, std::uint32_t building, const Eigen::Vector3d& p) {
  K::Ray_3 up(K::Point_3(p.x(), p.y(), p.z()), K::Vector_3(0.0123, 0.0317, 1.0));
  int crossings = 0;
  for (const auto& tri : building_triangles(mesh, building))
    if (CGAL::do_intersect(up, tri)) ++crossings;
  return crossings % 2 == 1;
}

/// What a volume must be, derived by the test from its own setup and not from the result: the
/// ground plane, the sweep length the set needs and whether the building's inside belongs to it.
struct Expected {
  double ground_z_m = 0;
  /// Untruncated: the length at which the highest vertex's segment reaches the ground; any
  /// longer sweep gives the same set above the ground. Truncated: max_length_m.
  double length_m = 0;
  bool truncated = false;
  bool includes_building = false;
};

double lowest_z(const CityMesh& mesh) {
  double z = std::numeric_limits<double>::infinity();
  for (const auto& t : mesh.triangles)
    for (auto i : t) z = std::min(z, mesh.vertices[i].z());
  return z;
}

double building_top(const CityMesh& mesh, std::uint32_t building) {
  double z = -std::numeric_limits<double>::infinity();
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
    if (mesh.triangle_building[t] == building)
      for (auto i : mesh.triangles[t]) z = std::max(z, mesh.vertices[i].z());
  return z;
}

/// The expectation for an untruncated volume over `ground` (NaN: the mesh's lowest vertex, as
/// docs/shadow_volumes.md defines the default ground).
Expected untruncated(const CityMesh& mesh, std::uint32_t building, const Eigen::Vector3d& sun,
                     bool includes_building, double ground = std::nan("")) {
  Expected e;
  e.ground_z_m = std::isnan(ground) ? lowest_z(mesh) : ground;
  e.length_m = (building_top(mesh, building) - e.ground_z_m) / sun.normalized().z();
  e.includes_building = includes_building;
  return e;
}

/// The result's own parameters agree with the expectation.
void expect_parameters(const ShadowVolume& v, const Expected& e) {
  EXPECT_EQ(v.ground_z_m, e.ground_z_m);
  EXPECT_EQ(v.includes_building, e.includes_building);
  if (e.truncated)
    EXPECT_EQ(v.sweep_length_m, e.length_m);
  else
    EXPECT_GE(v.sweep_length_m, e.length_m) << "the sweep must reach the ground";
}

/// Independent of the construction: the building's triangles, welded and oriented as a surface
/// on doubles, its holes filled (CGAL's triangulate_hole with a 2D CDT, as docs/shadow_volumes.md
/// step 1 says; on doubles here, exact there), intersect themselves, and the surface is not
/// several edge-connected parts that are each a solid (those are united into a solid instead).
/// Such a building has no inside to subtract, so its volume includes the building.
bool single_self_intersecting_surface(const CityMesh& mesh, std::uint32_t building) {
  std::vector<K::Point_3> points;
  std::vector<std::vector<std::size_t>> polygons;
  for (const auto& tri : building_triangles(mesh, building)) {
    polygons.push_back({points.size(), points.size() + 1, points.size() + 2});
    for (int i = 0; i < 3; ++i) points.push_back(tri[i]);
  }
  PMP::repair_polygon_soup(points, polygons);
  PMP::orient_polygon_soup(points, polygons);
  Mesh m;
  PMP::polygon_soup_to_polygon_mesh(points, polygons, m);
  std::vector<Mesh::Halfedge_index> borders;
  PMP::extract_boundary_cycles(m, std::back_inserter(borders));
  for (auto h : borders)
    PMP::triangulate_hole(m, h, CGAL::Emptyset_iterator(),
                          CGAL::parameters::use_2d_constrained_delaunay_triangulation(true));
  if (!PMP::does_self_intersect(m)) return false;
  std::vector<Mesh> parts;
  PMP::split_connected_components(m, parts);
  if (parts.size() == 1) return true;
  for (const Mesh& part : parts)
    if (!CGAL::is_closed(part) || PMP::does_self_intersect(part) || !PMP::does_bound_a_volume(part))
      return true;
  return false;
}

/// p is in the shadow volume: shaded and outside the building, or, for a volume that includes
/// its self-intersecting building, shaded.
bool brute_force_shaded(const CityMesh& mesh, std::uint32_t building, const Eigen::Vector3d& p,
                        const Eigen::Vector3d& sun, const Expected& e) {
  return segment_hits_building(mesh, building, p, sun.normalized(), e.length_m, e.ground_z_m) &&
         (e.includes_building || !inside_building(mesh, building, p));
}

/// Random points in the volume's bounding box (grown by 2 m): the locator says inside exactly
/// when the brute force says shaded, for every point farther than 1e-6 m from the surface (the
/// most the rounding repair may move it). The result's parameters must match `e` too.
void expect_matches_brute_force(const CityMesh& mesh, std::uint32_t building, const ShadowVolume& v,
                                const Eigen::Vector3d& sun, const Expected& e, int samples,
                                unsigned seed) {
  expect_parameters(v, e);
  EXPECT_LE(v.rounding_moved_m, 1e-6);
  ShadowVolumeLocator locator(v);
  Eigen::AlignedBox3d box;
  for (const auto& p : v.vertices) box.extend(p);
  box.min() -= Eigen::Vector3d::Constant(2.0);
  box.max() += Eigen::Vector3d::Constant(2.0);
  box.min().z() = e.ground_z_m - 1.0;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ux(box.min().x(), box.max().x()),
      uy(box.min().y(), box.max().y()), uz(box.min().z(), box.max().z());
  int inside = 0, outside = 0, mismatches = 0;
  for (int i = 0; i < samples; ++i) {
    Eigen::Vector3d p(ux(rng), uy(rng), uz(rng));
    if (locator.distance_to_surface(p) < 1e-6) continue;
    bool in = locator.side(p) == VolumeSide::kInside;
    bool truth = brute_force_shaded(mesh, building, p, sun, e);
    (in ? inside : outside)++;
    if (in != truth) {
      ++mismatches;
      if (mismatches < 5)
        ADD_FAILURE() << "point (" << p.transpose() << ") locator " << in << " brute force "
                      << truth;
    }
  }
  EXPECT_EQ(mismatches, 0);
  EXPECT_GT(inside, samples / 50) << "too few samples inside to mean anything";
  EXPECT_GT(outside, samples / 50);
}

TEST(ShadowVolume, BoxSunDueSouth45DegreesIsTheHandPrism) {
  CityMesh mesh;
  add_prism(mesh, 0, kSquare, kSquareTris, 20);
  // Sun due south at 45 deg: the shadow behind the 10 m wide, 20 m high box is a triangular
  // prism with legs 20 m (height) and 20 m (length on the ground): 10 * 20 * 20 / 2 = 2000 m^3.
  ShadowVolume v = helio::shadow::compute_shadow_volume(mesh, 0, Eigen::Vector3d(0, -1, 1));
  expect_valid(v);
  EXPECT_NEAR(v.volume_m3, 2000.0, 1e-6);
  EXPECT_NEAR(v.sun_elevation_rad, std::numbers::pi / 4, 1e-12);
  EXPECT_NEAR(v.sun_azimuth_rad, std::numbers::pi, 1e-12);
  EXPECT_FALSE(v.building_repaired);
  // Its cross-section: the point 5 m behind the north wall at 10 m height is shaded (its ray
  // meets the wall at 15 m), at 16 m it is not (the ray passes 1 m above the roof).
  ShadowVolumeLocator locator(v);
  EXPECT_EQ(locator.side({5, 15, 10}), VolumeSide::kInside);
  EXPECT_EQ(locator.side({5, 15, 16}), VolumeSide::kOutside);
  EXPECT_EQ(locator.side({5, 5, 10}), VolumeSide::kOutside);  // inside the building itself
  EXPECT_EQ(locator.side({5, -3, 1}), VolumeSide::kOutside);  // sunny side
}

TEST(ShadowVolume, BoxDiagonalSun) {
  CityMesh mesh;
  add_prism(mesh, 0, kSquare, kSquareTris, 20);
  // Sun from the south-west (azimuth 225), elevation 30: w = 10 (|sin| + |cos|) = 10 sqrt 2,
  // V = w H^2 cot(el) / 2 = 10 sqrt2 * 400 * sqrt3 / 2 = 2000 sqrt 6.
  const Eigen::Vector3d sun = sun_from(225, 30);
  ShadowVolume v = helio::shadow::compute_shadow_volume(mesh, 0, sun);
  expect_valid(v);
  EXPECT_NEAR(v.volume_m3, 2000.0 * std::sqrt(6.0), 1e-6);
  expect_matches_brute_force(mesh, 0, v, sun, untruncated(mesh, 0, sun, false), 1500, 1);
}

TEST(ShadowVolume, TruncatedAtMaximumLength) {
  CityMesh mesh;
  add_prism(mesh, 0, kSquare, kSquareTris, 20);
  // Due south 45 deg, L = 10 m along the ray: displacement d = 10/sqrt2 north and down. The
  // cross-section behind the box is {10 < y <= 10 + d, 0 <= z <= 20 - (y - 10)}: area
  // 20 d - d^2 / 2, times the 10 m width.
  ShadowVolumeOptions options;
  options.max_length_m = 10;
  ShadowVolume v =
      helio::shadow::compute_shadow_volume(mesh, 0, Eigen::Vector3d(0, -1, 1), options);
  expect_valid(v);
  const double d = 10 / std::sqrt(2.0);
  EXPECT_NEAR(v.volume_m3, 10 * (20 * d - d * d / 2), 1e-6);
  Expected e;
  e.ground_z_m = 0;  // the box's floor, the mesh's lowest vertex
  e.length_m = 10;
  e.truncated = true;
  expect_matches_brute_force(mesh, 0, v, Eigen::Vector3d(0, -1, 1), e, 1500, 2);
}

TEST(ShadowVolume, OpenBuildingWithoutFloorIsClosedFirst) {
  CityMesh mesh;
  add_prism(mesh, 0, kSquare, kSquareTris, 20, /*floor=*/false);
  ShadowVolume v = helio::shadow::compute_shadow_volume(mesh, 0, Eigen::Vector3d(0, -1, 1));
  expect_valid(v);
  EXPECT_TRUE(v.building_repaired);
  EXPECT_NEAR(v.volume_m3, 2000.0, 1e-6);  // as for the closed box
}

TEST(ShadowVolume, UShapeNonConvexHandVolumes) {
  CityMesh mesh;
  add_prism(mesh, 0, kU, kUTris, 10);
  // Sun due east. At height z (l = (10 - z) cot el): west of the U, 20 l; in the courtyard the
  // east arm's shadow, 10 min(l, 10) (the west arm stops it). The naive convex formula would
  // give only the 20 l part.
  // el = 45 deg: l <= 10, V = 30 * int_0^10 (10 - z) dz = 1500. The courtyard wedge touches
  // the west arm's foot exactly along an edge: a degenerate case for the exact kernel.
  ShadowVolume v45 = helio::shadow::compute_shadow_volume(mesh, 0, Eigen::Vector3d(1, 0, 1));
  expect_valid(v45);
  EXPECT_NEAR(v45.volume_m3, 1500.0, 1e-6);
  // cot el = 2: 20 * int 2 (10 - z) = 2000, courtyard 10 * (5 * 10 + int_5^10 2 (10 - z)) = 750.
  const Eigen::Vector3d sun2(2, 0, 1);
  ShadowVolume v2 = helio::shadow::compute_shadow_volume(mesh, 0, sun2);
  expect_valid(v2);
  EXPECT_NEAR(v2.volume_m3, 2750.0, 1e-6);
  expect_matches_brute_force(mesh, 0, v2, sun2, untruncated(mesh, 0, sun2, false), 1500, 3);
}

TEST(ShadowVolume, NonConvexShapesMatchBruteForceForSeveralSuns) {
  CityMesh mesh;
  add_prism(mesh, 0, kL, kLTris, 12);
  add_prism(mesh, 1, kU, kUTris, 9, /*floor=*/true, /*z0=*/0.5);  // raised: floor back-facing
  add_prism(mesh, 2, kL, kLTris, 7, /*floor=*/false);             // open: repaired first
  const std::array<std::array<double, 2>, 4> suns{{{30, 20}, {200, 60}, {290, 35}, {120, 8}}};
  unsigned seed = 10;
  for (std::uint32_t b = 0; b < 3; ++b) {
    for (const auto& [az, el] : suns) {
      SCOPED_TRACE("building " + std::to_string(b) + " azimuth " + std::to_string(az) +
                   " elevation " + std::to_string(el));
      const Eigen::Vector3d sun = sun_from(az, el);
      ShadowVolume v = helio::shadow::compute_shadow_volume(mesh, b, sun);
      expect_valid(v);
      EXPECT_EQ(v.ground_z_m, 0.0);  // the lowest vertex of the whole mesh
      expect_matches_brute_force(mesh, b, v, sun, untruncated(mesh, b, sun, false), 600, seed++);
    }
  }
}

TEST(ShadowVolume, SunBelowHorizonAndBadInput) {
  CityMesh mesh;
  add_prism(mesh, 0, kSquare, kSquareTris, 20);
  ShadowVolume v = helio::shadow::compute_shadow_volume(mesh, 0, sun_from(100, -3));
  EXPECT_EQ(v.status, ShadowVolumeStatus::kSunBelowHorizon);
  EXPECT_TRUE(v.triangles.empty());
  EXPECT_THROW(helio::shadow::compute_shadow_volume(mesh, 0, Eigen::Vector3d::Zero()),
               helio::RangeError);
  EXPECT_THROW(helio::shadow::compute_shadow_volume(mesh, 7, sun_from(100, 30)), helio::RangeError);
  ShadowVolumeOptions bad;
  bad.max_length_m = -1;
  EXPECT_THROW(helio::shadow::compute_shadow_volume(mesh, 0, sun_from(100, 30), bad),
               helio::RangeError);
  EXPECT_THROW(ShadowVolumeLocator{v}, helio::RangeError);
}

TEST(ShadowVolume, BatchNamesBuildingsAndReportsBrokenOnes) {
  CityMesh mesh;
  add_prism(mesh, 0, kSquare, kSquareTris, 20);
  // Building 1: two triangles only, no solid can be made of it.
  auto base = static_cast<std::uint32_t>(mesh.vertices.size());
  mesh.vertices.emplace_back(50, 0, 0);
  mesh.vertices.emplace_back(60, 0, 0);
  mesh.vertices.emplace_back(50, 0, 5);
  mesh.vertices.emplace_back(60, 0, 5);
  mesh.triangles.push_back({base, base + 1, base + 3});
  mesh.triangles.push_back({base, base + 3, base + 2});
  mesh.triangle_building.insert(mesh.triangle_building.end(), 2, 1);
  helio::shadow::SunPosition sun;
  sun.direction_enu = sun_from(180, 45);
  sun.azimuth_rad = std::numbers::pi;
  std::size_t calls = 0;
  auto out = helio::shadow::compute_shadow_volumes(mesh, sun, helio::shadow::UtcTime{1.7e9}, {}, {},
                                                   {"box", "wall"},
                                                   [&](std::size_t done, std::size_t total) {
                                                     ++calls;
                                                     EXPECT_EQ(total, 2u);
                                                     EXPECT_EQ(done, calls);
                                                   });
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].building_id, "box");
  EXPECT_EQ(out[0].status, ShadowVolumeStatus::kOk);
  EXPECT_EQ(out[0].time.unix_s, 1.7e9);
  EXPECT_EQ(out[1].status, ShadowVolumeStatus::kFailed);
  EXPECT_NE(out[1].problem.find("wall"), std::string::npos) << out[1].problem;
  EXPECT_EQ(calls, 2u);
}

}  // namespace

namespace {

/// Reads a building written by the extraction of a real bundle: "nv nf", vertices, triangles.
CityMesh read_building(const std::string& name) {
  std::ifstream in(std::string(HELIO_TEST_DATA_DIR) + "/shadow_volumes/" + name + ".txt");
  std::string comment;
  std::getline(in, comment);
  std::size_t nv = 0, nf = 0;
  in >> nv >> nf;
  CityMesh mesh;
  for (std::size_t i = 0; i < nv; ++i) {
    double x, y, z;
    in >> x >> y >> z;
    mesh.vertices.emplace_back(x, y, z);
  }
  for (std::size_t i = 0; i < nf; ++i) {
    std::uint32_t a, b, c;
    in >> a >> b >> c;
    mesh.triangles.push_back({a, b, c});
    mesh.triangle_building.push_back(0);
  }
  EXPECT_TRUE(in) << name;
  return mesh;
}

TEST(ShadowVolume, RealBerlinBuildingsMatchBruteForce) {
  // LoD2 buildings of the Berlin tile (tests/data/shadow_volumes, extracted from the imported
  // bundle); suns of a June morning and a winter noon at Berlin.
  for (const char* name : {"BLDG_0003000000250dc0"}) {
    CityMesh mesh = read_building(name);
    for (const auto& sun : {sun_from(110, 40), sun_from(180, 14)}) {
      SCOPED_TRACE(name);
      ShadowVolume v = helio::shadow::compute_shadow_volume(mesh, 0, sun);
      expect_valid(v);
      if (v.status == ShadowVolumeStatus::kOk)
        expect_matches_brute_force(
            mesh, 0, v, sun, untruncated(mesh, 0, sun, single_self_intersecting_surface(mesh, 0)),
            400, 77);
    }
  }
}

// Berlin buildings that used to crash the construction (segfault: a non-manifold intermediate
// mesh passed to corefinement, whose preconditions are unchecked in release builds) at
// 2024-06-21T10:00Z as run by `helio shadow-volumes`: same sun (sun_position at the bundle
// origin) and the same ground (the tile's lowest vertex, -0.00333 m local). Each must now give
// a closed volume that agrees with the brute-force ray test; volumes that touch themselves come
// from the Nef fallback and are checked as closed meshes with the exact volume. The fourth
// building of the crash report (BLDG_00030000002429fd, 156 triangles) passes too but takes
// about 30 s, too slow for the suite; `helio shadow-volumes` on the tile covers it.
TEST(ShadowVolume, FormerlyCrashingBerlinBuildingsMatchBruteForce) {
  const auto sun =
      helio::shadow::sun_position(52.49997031045103, 13.401463330630081, 32.65,
                                  helio::shadow::parse_iso8601("2024-06-21T10:00:00Z"));
  ASSERT_GT(sun.direction_enu.z(), 0.8);  // about 58 deg elevation
  ShadowVolumeOptions options;
  options.ground_z_m = -0.0033314713924212924;
  for (const char* name :
       {"BLDG_000300080046866c", "BLDG_000300000023f509", "BLDG_0003000b0072088d"}) {
    SCOPED_TRACE(name);
    CityMesh mesh = read_building(name);
    for (const auto& s : {sun.direction_enu, sun_from(110, 40)}) {
      ShadowVolume v = helio::shadow::compute_shadow_volume(mesh, 0, s, options);
      ASSERT_EQ(v.status, ShadowVolumeStatus::kOk) << v.problem;
      if (v.touches_itself) {
        // Closed, with the exact volume, and the same point set as the brute force.
        ASSERT_TRUE(v.usable());
        Mesh m = helio::shadow::to_surface_mesh<Mesh>(v);
        ASSERT_EQ(m.number_of_faces(), v.triangles.size());
        EXPECT_TRUE(CGAL::is_closed(m));
        EXPECT_NEAR(PMP::volume(m), v.volume_m3, 1e-6 * std::max(1.0, v.volume_m3));
      } else {
        expect_valid(v);
      }
      expect_matches_brute_force(
          mesh, 0, v, s,
          untruncated(mesh, 0, s, single_self_intersecting_surface(mesh, 0), options.ground_z_m),
          300, 91);
    }
  }
}

/// What CGAL says of the double mesh a volume returns, computed here: closed as a manifold
/// mesh; self-intersecting, or with a triangle whose three points lie on one line; bounding a
/// volume.
struct MeshChecks {
  bool closed = false, self_intersecting = false, bounds_volume = false;
};

MeshChecks check_mesh(const ShadowVolume& v) {
  MeshChecks c;
  Mesh m = helio::shadow::to_surface_mesh<Mesh>(v);
  c.closed = m.number_of_faces() == v.triangles.size() && CGAL::is_closed(m);
  for (const auto& t : v.triangles) {
    auto p = [&](int i) {
      const Eigen::Vector3d& q = v.vertices[t[i]];
      return K::Point_3(q.x(), q.y(), q.z());
    };
    if (CGAL::collinear(p(0), p(1), p(2))) c.self_intersecting = true;
  }
  if (!c.self_intersecting) c.self_intersecting = PMP::does_self_intersect(m);
  c.bounds_volume = c.closed && !c.self_intersecting && PMP::does_bound_a_volume(m);
  return c;
}

// This building goes through the Nef step, whose conversion back to a mesh by CGAL 5.5's
// convert_nef_polyhedron_to_polygon_soup segfaulted on one of its facets (now triangulated by
// our own CDT per facet). What the result reports of its mesh must be what CGAL says of that
// mesh, checked here.
TEST(ShadowVolume, ThinSliverBuildingReportsWhatItsMeshIs) {
  CityMesh mesh = read_building("BLDG_0003000b0037ad43");
  for (const auto& sun : {sun_from(110, 40), sun_from(180, 14)}) {
    ShadowVolume v = helio::shadow::compute_shadow_volume(mesh, 0, sun);
    ASSERT_EQ(v.status, ShadowVolumeStatus::kOk) << v.problem;
    const MeshChecks c = check_mesh(v);
    EXPECT_EQ(v.closed, c.closed);
    EXPECT_EQ(v.self_intersecting, c.self_intersecting);
    EXPECT_EQ(v.bounds_volume, c.bounds_volume);
    EXPECT_EQ(v.valid(), c.closed && !c.self_intersecting && c.bounds_volume);
    EXPECT_GT(v.volume_m3, 0.0);
  }
}

// Rounding the exact result's vertices to doubles made thin slivers of this building's volume
// self-intersect, and the Nef rebuild crashed CGAL 5.5's conversion (docs/shadow_volumes.md,
// steps 5 and 6): the building must get a usable closed volume that is the set the brute force
// shades, and one that passes all of CGAL's checks wherever the exact set is an embedded solid
// (at one of the two suns the exact set touches itself: `touches_itself`, closedness only).
TEST(ShadowVolume, RoundedMeshOfThinSliversStaysValid) {
  CityMesh mesh = read_building("BLDG_0003000b0037ad43");
  for (const auto& sun : {sun_from(110, 40), sun_from(180, 14)}) {
    ShadowVolume v = helio::shadow::compute_shadow_volume(mesh, 0, sun);
    ASSERT_EQ(v.status, ShadowVolumeStatus::kOk) << v.problem;
    ASSERT_TRUE(v.usable());
    const MeshChecks c = check_mesh(v);
    EXPECT_TRUE(c.closed);
    if (!v.touches_itself) expect_valid(v);
    expect_matches_brute_force(mesh, 0, v, sun,
                               untruncated(mesh, 0, sun, single_self_intersecting_surface(mesh, 0)),
                               400, 21);
  }
}

// The slot `helio shadow-volumes` runs in the main job on the Berlin tile: the sun at
// 2026-06-21T16:00+02:00 at the bundle origin, the ground at the tile's lowest vertex.
struct BerlinAfternoon {
  Eigen::Vector3d sun =
      helio::shadow::sun_position(52.49997031045103, 13.401463330630081, 32.65,
                                  helio::shadow::parse_iso8601("2026-06-21T16:00:00+02:00"))
          .direction_enu;
  ShadowVolumeOptions options = [] {
    ShadowVolumeOptions o;
    o.ground_z_m = -0.0033314713924212924;
    return o;
  }();

  /// The volume of the bundled building `name` in this slot, after checking that it is the set
  /// the brute force shades at `points` random points (seed `seed`).
  ShadowVolume volume_checked_by_brute_force(const char* name, int points, unsigned seed) const {
    const CityMesh mesh = read_building(name);
    ShadowVolume v = helio::shadow::compute_shadow_volume(mesh, 0, sun, options);
    if (v.status != ShadowVolumeStatus::kOk) {
      ADD_FAILURE() << name << ": " << v.problem;
      return v;
    }
    expect_matches_brute_force(
        mesh, 0, v, sun,
        untruncated(mesh, 0, sun, single_self_intersecting_surface(mesh, 0), options.ground_z_m),
        points, seed);
    return v;
  }
};

// The one volume `helio shadow-volumes` left out in that slot ("rounded mesh failed the
// validity checks").
TEST(ShadowVolume, BerlinAfternoonBuildingKeepsAValidRoundedMesh) {
  const BerlinAfternoon slot;
  ASSERT_GT(slot.sun.z(), 0.5);
  const ShadowVolume v = slot.volume_checked_by_brute_force("BLDG_00030000002429fd", 200, 29);
  ASSERT_EQ(v.status, ShadowVolumeStatus::kOk);
  const MeshChecks c = check_mesh(v);
  EXPECT_TRUE(c.closed);
  EXPECT_TRUE(v.usable());
  if (!v.touches_itself) {
    EXPECT_FALSE(c.self_intersecting);
    EXPECT_TRUE(c.bounds_volume);
  }
}

// The building `helio shadow-volumes` left out in the same slot after that fix ("rounded mesh
// failed the validity checks"): two vertices of its exact volume, 1.8e-17 m apart, round to
// the same double point, so every triangle on the edge between them turns into a segment. The
// double mesh returned must pass CGAL's three checks (computed here on it) and be the set the
// brute force shades (a self-intersecting surface: the building's inside included).
TEST(ShadowVolume, BerlinAfternoonVerticesRoundingOntoOnePointAreWelded) {
  const ShadowVolume v =
      BerlinAfternoon{}.volume_checked_by_brute_force("BLDG_0003000a004883d2", 300, 31);
  ASSERT_EQ(v.status, ShadowVolumeStatus::kOk);
  const MeshChecks c = check_mesh(v);
  EXPECT_TRUE(c.closed);
  EXPECT_FALSE(c.self_intersecting);
  EXPECT_TRUE(c.bounds_volume);
  EXPECT_TRUE(v.valid());
  EXPECT_GE(v.rounding_edits, 1);  // the weld
}

// A closed box whose roof is a fan round one vertex pulled out through the north wall: a
// single connected surface that intersects itself, with no well-defined inside to subtract.
// Its volume must be exactly the set the exact point test shades, the building's inside
// included.
TEST(ShadowVolume, SelfIntersectingSurfaceVolumeIsEverythingItsSegmentsMeet) {
  CityMesh mesh;
  add_prism(mesh, 0, kSquare, {}, 10);  // walls only: bottom corners 0..3, top corners 4..7
  const auto centre = static_cast<std::uint32_t>(mesh.vertices.size());
  mesh.vertices.emplace_back(5, 14, 5);  // the roof fan's centre, outside the wall y = 10
  for (std::uint32_t i = 0; i < 4; ++i) mesh.triangles.push_back({4 + i, 4 + (i + 1) % 4, centre});
  mesh.triangles.push_back({0, 2, 1});  // floor, facing down
  mesh.triangles.push_back({0, 3, 2});
  mesh.triangle_building.resize(mesh.triangles.size(), 0);
  for (const auto& sun : {sun_from(0, 50), sun_from(200, 40), sun_from(110, 35)}) {
    ShadowVolume v = helio::shadow::compute_shadow_volume(mesh, 0, sun);
    ASSERT_EQ(v.status, ShadowVolumeStatus::kOk) << v.problem;
    EXPECT_TRUE(v.includes_building);
    ASSERT_TRUE(v.usable());
    expect_matches_brute_force(mesh, 0, v, sun, untruncated(mesh, 0, sun, true), 1500, 5);
  }
}

// Real LoD2 buildings of the Berlin tile whose surfaces intersect themselves (overlapping walls
// of one surface), formerly reported without a volume.
TEST(ShadowVolume, SelfIntersectingBerlinBuildingsMatchBruteForce) {
  ShadowVolumeOptions options;
  options.ground_z_m = -0.0033314713924212924;  // the tile's lowest vertex
  for (const char* name : {"BLDG_000300000023ee16", "BLDG_0003000000250372"}) {
    SCOPED_TRACE(name);
    CityMesh mesh = read_building(name);
    for (const auto& sun : {sun_from(149.3, 58.2), sun_from(110, 40)}) {
      ShadowVolume v = helio::shadow::compute_shadow_volume(mesh, 0, sun, options);
      ASSERT_EQ(v.status, ShadowVolumeStatus::kOk) << v.problem;
      ASSERT_TRUE(v.usable());
      Mesh m = helio::shadow::to_surface_mesh<Mesh>(v);
      EXPECT_TRUE(CGAL::is_closed(m));
      EXPECT_NEAR(PMP::volume(m), v.volume_m3, 1e-6 * std::max(1.0, v.volume_m3));
      ASSERT_TRUE(single_self_intersecting_surface(mesh, 0));
      expect_matches_brute_force(mesh, 0, v, sun,
                                 untruncated(mesh, 0, sun, true, options.ground_z_m), 400, 13);
    }
  }
}

}  // namespace

namespace {

using helio::shadow::compute_shadow_volume;

/// Options whose stop request turns true at poll n + 1, counting its polls in `calls`.
ShadowVolumeOptions stopping_after(int& calls, int n) {
  ShadowVolumeOptions options;
  options.should_stop = [&calls, n] { return ++calls > n; };
  return options;
}

/// Options whose stop request never stops and counts its polls in `polls`.
ShadowVolumeOptions counting_polls(int& polls) {
  ShadowVolumeOptions options;
  options.should_stop = [&polls] {
    ++polls;
    return false;
  };
  return options;
}

// should_stop is polled between the exact Boolean steps. Counting the polls of a full run with
// a request that never stops gives P; a request that turns true at poll n + 1 <= P must abandon
// the building right there (exactly n + 1 calls: nothing runs after the first true).
TEST(ShadowVolume, ShouldStopCancelsBetweenBooleanSteps) {
  CityMesh mesh;
  add_prism(mesh, 0, kU, kUTris, 10);
  const Eigen::Vector3d sun(2, 0, 1);  // hand volume 2750 m^3 (UShapeNonConvexHandVolumes)
  int polls = 0;
  const ShadowVolumeOptions counting = counting_polls(polls);
  const ShadowVolume full = compute_shadow_volume(mesh, 0, sun, counting);
  expect_valid(full);
  EXPECT_NEAR(full.volume_m3, 2750.0, 1e-6);
  ASSERT_GE(polls, 4) << "the construction polls between its Boolean steps";
  // An empty should_stop gives the same volume, vertex for vertex.
  const ShadowVolume plain = compute_shadow_volume(mesh, 0, sun);
  expect_valid(plain);
  EXPECT_EQ(plain.vertices, full.vertices);
  EXPECT_EQ(plain.triangles, full.triangles);
  EXPECT_EQ(plain.volume_m3, full.volume_m3);

  for (int n : {0, 1, polls / 2, polls - 1}) {
    SCOPED_TRACE("stop at poll " + std::to_string(n + 1) + " of " + std::to_string(polls));
    int calls = 0;
    const ShadowVolumeOptions options = stopping_after(calls, n);
    const ShadowVolume v = compute_shadow_volume(mesh, 0, sun, options);
    EXPECT_EQ(v.status, ShadowVolumeStatus::kCancelled);
    EXPECT_STREQ(helio::shadow::to_string(v.status), "cancelled");
    EXPECT_EQ(v.problem, "cancelled");
    EXPECT_EQ(calls, n + 1);
    EXPECT_TRUE(v.vertices.empty());
    EXPECT_TRUE(v.triangles.empty());
    EXPECT_EQ(v.volume_m3, 0.0);
    EXPECT_FALSE(v.valid());
    EXPECT_FALSE(v.usable());
    EXPECT_EQ(v.building, 0u);
  }
  // Turning true only after the last poll changes nothing.
  int calls = 0;
  ShadowVolumeOptions late;
  late.should_stop = [&] { return ++calls > polls; };
  const ShadowVolume v = compute_shadow_volume(mesh, 0, sun, late);
  expect_valid(v);
  EXPECT_EQ(v.volume_m3, full.volume_m3);
  EXPECT_EQ(calls, polls);
}

// In a batch, once a building is cancelled the remaining ones are cancelled too, without work:
// the caller's should_stop is not called again.
TEST(ShadowVolume, BatchStaysCancelledAfterTheFirstCancel) {
  CityMesh mesh;
  add_prism(mesh, 0, kSquare, kSquareTris, 20);
  Polygon2 shifted = kSquare, far = kSquare;
  for (auto& p : shifted) p[0] += 40;
  for (auto& p : far) p[0] += 80;
  add_prism(mesh, 1, shifted, kSquareTris, 20);
  add_prism(mesh, 2, far, kSquareTris, 20);
  helio::shadow::SunPosition sun;
  sun.direction_enu = Eigen::Vector3d(0, -1, 1).normalized();
  sun.azimuth_rad = std::numbers::pi;
  int first = 0;  // polls that building 0 alone needs
  const ShadowVolumeOptions counting = counting_polls(first);
  ASSERT_EQ(compute_shadow_volume(mesh, 0, sun.direction_enu, counting).status,
            ShadowVolumeStatus::kOk);
  int calls = 0;
  ShadowVolumeOptions options;
  options.should_stop = [&] { return ++calls > first; };  // true at building 1's first poll
  std::size_t reported = 0;
  const auto out = helio::shadow::compute_shadow_volumes(mesh, sun, helio::shadow::UtcTime{1.7e9},
                                                         options, {}, {"a", "b", "c"},
                                                         [&](std::size_t done, std::size_t total) {
                                                           EXPECT_EQ(total, 3u);
                                                           reported = done;
                                                         });
  ASSERT_EQ(out.size(), 3u);
  EXPECT_EQ(out[0].status, ShadowVolumeStatus::kOk);
  EXPECT_NEAR(out[0].volume_m3, 2000.0, 1e-6);  // BoxSunDueSouth45DegreesIsTheHandPrism
  for (std::size_t i : {1u, 2u}) {
    EXPECT_EQ(out[i].status, ShadowVolumeStatus::kCancelled) << i;
    EXPECT_EQ(out[i].problem, "cancelled") << i;
    EXPECT_EQ(out[i].building, i);
    EXPECT_EQ(out[i].building_id, i == 1 ? "b" : "c");
    EXPECT_EQ(out[i].time.unix_s, 1.7e9);
    EXPECT_TRUE(out[i].triangles.empty());
  }
  EXPECT_EQ(calls, first + 1);
  EXPECT_EQ(reported, 3u);
}

// The same on real Berlin buildings: a solid one, whose construction also polls inside its
// corefinements (CGAL visitor), and a self-intersecting one (Nef unions). Abandoning a step
// part-way returns cleanly (the sanitizer build checks that nothing leaks) and nothing runs
// after the first true.
TEST(ShadowVolume, ShouldStopAbandonsRealBuildingsAnywhere) {
  for (const char* name : {"BLDG_0003000000250dc0", "BLDG_0003000000250372"}) {
    SCOPED_TRACE(name);
    CityMesh mesh = read_building(name);
    const Eigen::Vector3d sun = sun_from(110, 40);
    int polls = 0;
    const ShadowVolumeOptions counting = counting_polls(polls);
    const ShadowVolume full = compute_shadow_volume(mesh, 0, sun, counting);
    ASSERT_EQ(full.status, ShadowVolumeStatus::kOk) << full.problem;
    for (int i = 0; i < 8; ++i) {
      const int n = i * (polls - 1) / 7;
      SCOPED_TRACE("stop at poll " + std::to_string(n + 1) + " of " + std::to_string(polls));
      int calls = 0;
      const ShadowVolumeOptions options = stopping_after(calls, n);
      const ShadowVolume v = compute_shadow_volume(mesh, 0, sun, options);
      EXPECT_EQ(v.status, ShadowVolumeStatus::kCancelled);
      EXPECT_EQ(calls, n + 1);
      EXPECT_TRUE(v.triangles.empty());
    }
    int calls = 0;
    ShadowVolumeOptions late;
    late.should_stop = [&] { return ++calls > polls; };
    const ShadowVolume v = compute_shadow_volume(mesh, 0, sun, late);
    EXPECT_EQ(v.status, ShadowVolumeStatus::kOk);
    // The same exact volume (its vertices can come out in another order from run to run).
    EXPECT_EQ(v.volume_m3, full.volume_m3);
    EXPECT_EQ(calls, polls);
  }
}

// The per-building time limit fails the building that runs out of time, naming the limit, and
// the batch goes on (unlike a cancel, which stops the rest). A limit of 1 ns has passed by the
// first poll; a limit of a day never does.
TEST(ShadowVolume, BuildingTimeLimitFailsThatBuildingAndTheBatchGoesOn) {
  CityMesh mesh;
  add_prism(mesh, 0, kSquare, kSquareTris, 20);
  Polygon2 shifted = kSquare;
  for (auto& p : shifted) p[0] += 40;
  add_prism(mesh, 1, shifted, kSquareTris, 20);
  helio::shadow::SunPosition sun;
  sun.direction_enu = Eigen::Vector3d(0, -1, 1).normalized();
  sun.azimuth_rad = std::numbers::pi;
  ShadowVolumeOptions options;
  options.building_time_limit_s = 1e-9;
  const auto out = helio::shadow::compute_shadow_volumes(mesh, sun, helio::shadow::UtcTime{1.7e9},
                                                         options, {}, {"a", "b"});
  ASSERT_EQ(out.size(), 2u);
  for (const auto& v : out) {
    EXPECT_EQ(v.status, ShadowVolumeStatus::kFailed);
    EXPECT_NE(v.problem.find("limit of 1e-09 s per building"), std::string::npos) << v.problem;
    EXPECT_TRUE(v.triangles.empty());
  }
  options.building_time_limit_s = 86400;
  const auto ok =
      helio::shadow::compute_shadow_volumes(mesh, sun, helio::shadow::UtcTime{1.7e9}, options);
  ASSERT_EQ(ok.size(), 2u);
  for (const auto& v : ok) EXPECT_NEAR(v.volume_m3, 2000.0, 1e-6);
  for (double bad : {0.0, -1.0, std::nan("")}) {
    options.building_time_limit_s = bad;
    EXPECT_THROW(compute_shadow_volume(mesh, 0, sun.direction_enu, options), helio::RangeError);
  }
}

// The per-building limit counts the building's CPU time, not the wall clock: a poll that waits
// 1.1 s (as a building does when other processes hold the cores) does not use up a 1 s limit.
TEST(ShadowVolume, BuildingTimeLimitCountsCpuTimeNotWaiting) {
  CityMesh mesh;
  add_prism(mesh, 0, kSquare, kSquareTris, 20);
  ShadowVolumeOptions options;
  options.building_time_limit_s = 1.0;
  bool waited = false;
  options.should_stop = [&waited] {
    if (!waited) std::this_thread::sleep_for(std::chrono::milliseconds(1100));
    waited = true;
    return false;
  };
  const auto v = compute_shadow_volume(mesh, 0, Eigen::Vector3d(0, -1, 1), options);
  ASSERT_TRUE(waited);
  EXPECT_EQ(v.status, ShadowVolumeStatus::kOk) << v.problem;
  EXPECT_NEAR(v.volume_m3, 2000.0, 1e-6);
}

}  // namespace
