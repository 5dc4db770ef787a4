// Whole-import tests on the real cities: counts, origins against the places' independent
// coordinates, true north, solidity on a real city, bundle round trip.
#include "helio/mapping/bundle.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/mapping/georeference.hpp"
#include "helio/mapping/importers.hpp"
#include "helio/mapping/units.hpp"

#include <CGAL/AABB_face_graph_triangle_primitive.h>
#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Side_of_triangle_mesh.h>
#include <CGAL/Surface_mesh.h>
#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>
#include <random>
#include <set>

namespace helio::mapping {
namespace {

const std::filesystem::path kCities = std::filesystem::path(HELIO_ASSETS_DIR) / "cities";

CityBundle import_one(const std::filesystem::path& file, double res = 2.0) {
  ImportRequest req;
  req.sources = {file};
  req.voxelize.resolution_m = res;
  return import_city(req);
}

std::size_t count_top_level(const CityBundle& b) {
  std::size_t n = 0;
  for (const auto& x : b.buildings) n += x.parent_id.empty();
  return n;
}

// Independent coordinates of the places (from the data's provenance / the map sheets).
struct Place {
  const char* file;
  double lat, lon, tolerance_deg;
};

TEST(Import, OriginsLieInTheirCities) {
  const std::vector<Place> places = {
      // Berlin-Kreuzberg tile 3910_5817: UTM33 391-392 km E, 5817-5818 km N, ~52.50 N 13.40 E.
      {"berlin/kreuzberg_3910_5817.gml", 52.50, 13.40, 0.02},
      // Zurich city centre 47.37 N 8.54 E.
      {"zurich/zurich_subset_lod2.city.json", 47.37, 8.54, 0.05},
      // Delft 52.01 N 4.36 E.
      {"delft/delft.city.json", 52.01, 4.36, 0.05},
      // PLATEAU mesh 53395404: 5339 -> 35.333 N 139 E; 54 -> +0.4167, +0.5; 04 -> +0, +0.05.
      {"tokyo/53395404_bldg_6697_op.gml", 35.75 + 0.0042, 139.55 + 0.0063, 0.02},
      // Mesh 53392589 (Ota-ku): 35.5667 N 139.7375 E at the sheet's corner, sheet 1/120 deg.
      {"tokyo/53392589_ota_buildings.osm", 35.5667 + 0.0042, 139.7375 + 0.0063, 0.02},
      // The file name gives its bounding box: 10.068..10.071 E, 48.135..48.137 N.
      {"munich/munich_10.068_48.135_10.071_48.137.osm", 48.136, 10.0695, 0.01},
  };
  for (const auto& p : places) {
    SCOPED_TRACE(p.file);
    const auto b = import_one(kCities / p.file, 4.0);
    EXPECT_NEAR(b.metadata.origin.lat_deg, p.lat, p.tolerance_deg);
    EXPECT_NEAR(b.metadata.origin.lon_deg, p.lon, p.tolerance_deg);
    EXPECT_GT(b.metadata.buildings, 0u);
  }
}

TEST(Import, BuildingCountsOfTheRealCities) {
  EXPECT_EQ(import_one(kCities / "berlin/kreuzberg_3910_5817.gml").metadata.buildings, 166u);
  const auto zurich = import_one(kCities / "zurich/zurich_subset_lod2.city.json");
  // 49 Buildings whose geometry is in 161 BuildingParts: every part names one of 49 parents.
  std::set<std::string> parents;
  for (const auto& b : zurich.buildings)
    if (!b.parent_id.empty()) parents.insert(b.parent_id);
  EXPECT_EQ(zurich.buildings.size() - count_top_level(zurich), 161u);
  EXPECT_EQ(parents.size(), 49u);
  EXPECT_EQ(zurich.metadata.buildings, 49u);
  EXPECT_EQ(zurich.metadata.building_parts, 161u);
  EXPECT_EQ(import_one(kCities / "delft/delft.city.json").metadata.buildings, 160u);
  EXPECT_EQ(import_one(kCities / "tokyo/53395404_bldg_6697_op.gml").metadata.buildings, 657u);
  std::size_t ways = 0;
  for (const auto& b : import_one(kCities / "tokyo/53392589_ota_buildings.osm").buildings)
    ways += b.id.rfind('w', 0) == 0;
  EXPECT_EQ(ways, 2249u);
}

TEST(Import, LocalFrameIsTrueNorthNotGridNorth) {
  // In UTM zone 33 (central meridian 15 E) at 13.40 E, 52.50 N grid north is rotated from
  // true north by the meridian convergence gamma = atan(tan(lon - lon0) sin(lat)) = -1.27 deg.
  // A northing step of 1000 m at constant easting must move east by tan(gamma) * 1000 m
  // in the true-north local frame. West of the central meridian grid north is rotated
  // anticlockwise from true north, so the step goes west: tan(gamma) * 1000 m * k0.
  const Georeference g("EPSG:25833", GeoPoint{52.50, 13.40, 0});
  const Eigen::Vector3d a = g.to_local({391500, 5817800, 40});
  const Eigen::Vector3d b = g.to_local({391500, 5818800, 40});
  const double gamma = std::atan(std::tan(deg_to_rad(13.40 - 15.0)) * std::sin(deg_to_rad(52.50)));
  EXPECT_NEAR((b - a).x(), std::tan(gamma) * 1000.0 * 0.9996, 0.5);
  EXPECT_NEAR(g.meridian_convergence_rad(), gamma, 1e-4);  // PROJ's convergence agrees
  // Heights pass through: local z is the height above the origin (up to curvature).
  EXPECT_NEAR(a.z(), 40.0, 0.1);
}

TEST(Import, BerlinIsSolidAgainstCgalOnClosedBuildings) {
  using K = CGAL::Exact_predicates_inexact_constructions_kernel;
  using Mesh = CGAL::Surface_mesh<K::Point_3>;
  const auto bundle = import_one(kCities / "berlin/kreuzberg_3910_5817.gml", 1.0);
  const std::set<std::string> open(bundle.metadata.validation.open_buildings.begin(),
                                   bundle.metadata.validation.open_buildings.end());
  // The whole city's surface, to keep sample points more than a voxel diagonal from it.
  Mesh all;
  for (const auto& v : bundle.mesh.vertices) all.add_vertex(K::Point_3(v.x(), v.y(), v.z()));
  for (const auto& t : bundle.mesh.triangles)
    all.add_face(Mesh::Vertex_index(t[0]), Mesh::Vertex_index(t[1]), Mesh::Vertex_index(t[2]));
  using Tree =
      CGAL::AABB_tree<CGAL::AABB_traits<K, CGAL::AABB_face_graph_triangle_primitive<Mesh>>>;
  Tree surfaces(faces(all).first, faces(all).second, all);
  surfaces.accelerate_distance_queries();
  // Exact point-in-solid testers for the closed buildings; boxes of the open ones, where
  // there is no exact truth to compare with.
  std::vector<Mesh> solids;
  std::vector<Eigen::AlignedBox3d> solid_boxes, open_boxes;
  for (const auto& b : bundle.buildings) {
    Eigen::AlignedBox3d box;
    for (const auto& p : b.vertices) box.extend(p);
    Mesh m;
    std::vector<Mesh::Vertex_index> vi;
    for (const auto& p : b.vertices) vi.push_back(m.add_vertex(K::Point_3(p.x(), p.y(), p.z())));
    bool ok = !open.count(b.id);
    for (const auto& t : b.triangles)
      ok = ok && m.add_face(vi[t[0]], vi[t[1]], vi[t[2]]) != Mesh::null_face();
    if (ok && CGAL::is_closed(m)) {
      solids.push_back(std::move(m));
      solid_boxes.push_back(box);
    } else {
      open_boxes.push_back(box);
    }
  }
  std::vector<std::unique_ptr<CGAL::Side_of_triangle_mesh<Mesh, K>>> inside;
  for (const auto& m : solids)
    inside.push_back(std::make_unique<CGAL::Side_of_triangle_mesh<Mesh, K>>(m));
  const auto city = bundle.metadata.bbox;
  // Below the highest building base the voxeliser fills the space under buildings down to
  // the ground (no terrain model), where a closed mesh says "outside": sample above it.
  double highest_base = 0;
  for (const auto& b : bundle.buildings) {
    double base = b.vertices.front().z();
    for (const auto& p : b.vertices) base = std::min(base, p.z());
    highest_base = std::max(highest_base, base);
  }
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> ux(city.min().x(), city.max().x()),
      uy(city.min().y(), city.max().y()), uz(highest_base, city.max().z() + 5);
  std::size_t checked = 0, agree = 0, inside_count = 0;
  for (int i = 0; i < 60000; ++i) {
    const Eigen::Vector3d p(ux(rng), uy(rng), uz(rng));
    const K::Point_3 q(p.x(), p.y(), p.z());
    if (std::any_of(open_boxes.begin(), open_boxes.end(),
                    [&](const auto& b) { return b.contains(p); }))
      continue;
    if (surfaces.squared_distance(q) <= 3.0) continue;  // within a 1 m voxel's diagonal
    bool in = false;
    for (std::size_t k = 0; k < solids.size() && !in; ++k)
      in = solid_boxes[k].contains(p) && (*inside[k])(q) == CGAL::ON_BOUNDED_SIDE;
    ++checked;
    inside_count += in;
    agree += in == (bundle.occupancy->state(p) == CellState::kOccupied);
  }
  std::cout << "solidity: " << agree << " of " << checked << " sampled points agree ("
            << inside_count << " inside " << solids.size() << " closed buildings)\n";
  EXPECT_GT(solids.size(), 50u);
  EXPECT_GT(inside_count, 500u);  // the sample reaches into the buildings
  EXPECT_GT(checked, 5000u);
  EXPECT_GE(static_cast<double>(agree) / static_cast<double>(checked), 0.999)
      << agree << " of " << checked << " (" << inside_count << " inside)";
}

TEST(Import, BundleRoundTripsThroughDisk) {
  const auto dir = std::filesystem::temp_directory_path() / "helio_test_bundle_roundtrip";
  std::filesystem::remove_all(dir);
  const auto bundle = import_one(kCities / "small/delft-citygml2.xml", 1.0);
  write_bundle(bundle, dir);
  const auto loaded = load_bundle(dir);
  EXPECT_EQ(loaded.metadata.bundle_id, bundle.metadata.bundle_id);
  EXPECT_EQ(loaded.buildings.size(), bundle.buildings.size());
  EXPECT_EQ(loaded.mesh.triangles.size(), bundle.mesh.triangles.size());
  for (std::size_t i = 0; i < bundle.buildings.size(); ++i) {
    EXPECT_EQ(loaded.buildings[i].id, bundle.buildings[i].id);
    EXPECT_EQ(loaded.buildings[i].triangles.size(), bundle.buildings[i].triangles.size());
  }
  // The occupancy survives: same state at every cell centre of the bbox.
  const auto box = bundle.metadata.bbox;
  for (double x = box.min().x(); x < box.max().x(); x += 0.7)
    for (double y = box.min().y(); y < box.max().y(); y += 0.7)
      for (double z = 0.3; z < box.max().z(); z += 0.7)
        ASSERT_EQ(loaded.occupancy->state({x, y, z}), bundle.occupancy->state({x, y, z}));
  const auto j = metadata_to_json(loaded.metadata);
  for (const char* key : {"buildings", "triangles", "crs", "origin", "bbox", "resolution"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["crs"], "EPSG:7415");
  std::filesystem::remove_all(dir);
}

TEST(Import, SourcesWithoutCrsNeedOne) {
  // The Rotterdam subset declares no CRS (Dutch RD metres per its provenance).
  ImportRequest req;
  req.sources = {kCities / "rotterdam/rotterdam_subset.city.json"};
  EXPECT_THROW(import_city(req), helio::CrsError);
  req.options.crs_override = "EPSG:28992";
  const auto b = import_city(req);
  EXPECT_NEAR(b.metadata.origin.lat_deg, 51.92, 0.05);  // Rotterdam 51.92 N 4.48 E
  EXPECT_NEAR(b.metadata.origin.lon_deg, 4.48, 0.05);
}

TEST(Import, WrongCrsIsRejected) {
  ImportRequest req;
  req.sources = {kCities / "berlin/kreuzberg_3910_5817.gml"};
  req.options.crs_override = "EPSG:4326";  // metres read as degrees
  EXPECT_THROW(import_city(req), helio::Error);
  req.options.crs_override = "EPSG:999999";
  EXPECT_THROW(import_city(req), helio::Error);
}

}  // namespace
}  // namespace helio::mapping

namespace helio::mapping {
namespace {

TEST(Import, EveryBundledCityImports) {
  // Every city file shipped in assets/cities, at a coarse resolution; the two CityJSON files
  // without a CRS are Dutch RD New (EPSG:28992) per their provenance.
  struct Source {
    const char* file;
    const char* crs;
    double lat, lon;  // independent coordinates of the place
  };
  const std::vector<Source> sources = {
      {"denhaag/DH_01_subs.city.json", "EPSG:28992", 52.08, 4.30},
      {"rotterdam/rotterdam_subset.city.json", "EPSG:28992", 51.92, 4.48},
      {"monaco/monaco.osm.pbf", "", 43.74, 7.42},
      {"small/zurich-lod2-citygml1.xml", "", 47.37, 8.54},
      {"small/delft-citygml2.xml", "", 52.01, 4.36},
  };
  for (const auto& s : sources) {
    SCOPED_TRACE(s.file);
    ImportRequest req;
    req.sources = {kCities / s.file};
    req.options.crs_override = s.crs;
    req.voxelize.resolution_m = 4.0;
    const auto b = import_city(req);
    EXPECT_GT(b.metadata.buildings, 0u);
    EXPECT_NEAR(b.metadata.origin.lat_deg, s.lat, 0.06);
    EXPECT_NEAR(b.metadata.origin.lon_deg, s.lon, 0.06);
  }
}

}  // namespace
}  // namespace helio::mapping
