// The synthetic city generator (bench/synthetic/synthetic_city.hpp, docs/synthetic_city.md)
// against independent truth: its distributions against the real Berlin LoD2 buildings of
// assets/cities/berlin, both measured here from the meshes Helio's reader returns; overlaps
// by brute force over all pairs with CGAL's exact Boolean operations; importability by running
// `helio import` on a generated city.
#include "support/cli.hpp"
#include "support/files.hpp"
#include "synthetic_city.hpp"

#include "helio/mapping/importers.hpp"

#include <CGAL/Boolean_set_operations_2.h>
#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/Polygon_2.h>
#include <CGAL/Polygon_with_holes_2.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
namespace syn = helio::synthetic;
using Kernel = CGAL::Exact_predicates_exact_constructions_kernel;
using Polygon = CGAL::Polygon_2<Kernel>;

const fs::path kBerlinDir = fs::path(HELIO_ASSETS_DIR) / "cities" / "berlin";

// The tested city: 2 x 2 km (the area the performance measurement imports), seed 1.
syn::SyntheticCityOptions tested_city() {
  syn::SyntheticCityOptions o;
  o.seed = 1;
  o.width_m = o.depth_m = 2000;
  return o;
}

std::string cityjson_text(const syn::SyntheticCityOptions& options) {
  std::ostringstream out;
  syn::write_cityjson(syn::generate_city(options), options, out);
  return out.str();
}

// Per building (a Building with its parts): footprint area as half the horizontal projection
// of its triangles, height as highest minus lowest vertex; coverage as the footprint area over
// the bounding box of all buildings.
struct Measured {
  std::vector<double> area_m2, height_m;
  double coverage = 0;
};

Measured measure(const std::vector<fs::path>& files) {
  struct Acc {
    double area = 0, zmin = std::numeric_limits<double>::infinity(), zmax = -zmin;
  };
  std::map<std::string, Acc> buildings;
  double x0 = std::numeric_limits<double>::infinity(), y0 = x0, x1 = -x0, y1 = -x0;
  for (const auto& f : files) {
    for (const auto& b : helio::mapping::read_city_file(f, {}).buildings) {
      Acc& a = buildings[b.parent_id.empty() ? b.id : b.parent_id];
      for (const auto& t : b.triangles) {
        const auto &p = b.vertices[t[0]], &q = b.vertices[t[1]], &r = b.vertices[t[2]];
        a.area +=
            0.25 * std::abs((q.x() - p.x()) * (r.y() - p.y()) - (r.x() - p.x()) * (q.y() - p.y()));
      }
      for (const auto& v : b.vertices) {
        a.zmin = std::min(a.zmin, v.z());
        a.zmax = std::max(a.zmax, v.z());
        x0 = std::min(x0, v.x());
        y0 = std::min(y0, v.y());
        x1 = std::max(x1, v.x());
        y1 = std::max(y1, v.y());
      }
    }
  }
  Measured m;
  double total = 0;
  for (const auto& [id, a] : buildings) {
    m.area_m2.push_back(a.area);
    m.height_m.push_back(a.zmax - a.zmin);
    total += a.area;
  }
  m.coverage = total / ((x1 - x0) * (y1 - y0));
  return m;
}

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const auto i = static_cast<std::size_t>(pos);
  return i + 1 < v.size() ? v[i] + (pos - static_cast<double>(i)) * (v[i + 1] - v[i]) : v[i];
}

double share_below(const std::vector<double>& v, double x) {
  return static_cast<double>(std::count_if(v.begin(), v.end(), [x](double y) { return y < x; })) /
         static_cast<double>(v.size());
}

// Two-sample Kolmogorov-Smirnov statistic: the largest gap between the empirical CDFs.
double ks_statistic(std::vector<double> a, std::vector<double> b) {
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  double d = 0;
  std::size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    const double x = std::min(a[i], b[j]);
    while (i < a.size() && a[i] <= x) ++i;
    while (j < b.size() && b[j] <= x) ++j;
    d = std::max(d, std::abs(static_cast<double>(i) / static_cast<double>(a.size()) -
                             static_cast<double>(j) / static_cast<double>(b.size())));
  }
  return d;
}

// The generated sample against Berlin's: the share of generated values below each Berlin
// quartile within kQuartileShareTolerance of 25 / 50 / 75 %, and the two samples not told apart
// by a two-sample Kolmogorov-Smirnov test at the 1 % level (critical value
// 1.628 sqrt((n + m) / (n m)), the standard asymptotic formula).
constexpr double kQuartileShareTolerance = 0.07;
constexpr double kKsCoefficient1Percent = 1.628;

void expect_same_distribution(const std::vector<double>& generated,
                              const std::vector<double>& berlin, const char* what) {
  for (const double q : {0.25, 0.5, 0.75}) {
    EXPECT_NEAR(share_below(generated, quantile(berlin, q)), q, kQuartileShareTolerance)
        << what << ": share of generated buildings below Berlin's " << q << " quantile "
        << quantile(berlin, q) << " (generated " << quantile(generated, q) << ")";
  }
  const double n = static_cast<double>(generated.size()), m = static_cast<double>(berlin.size());
  EXPECT_LT(ks_statistic(generated, berlin), kKsCoefficient1Percent * std::sqrt((n + m) / (n * m)))
      << what;
}

TEST(SyntheticCity, TheSameSeedWritesTheSameBytesAndAnotherSeedAnotherCity) {
  const auto options = tested_city();
  helio::test::TempDir dir("helio_synth_");
  const auto a = dir.write("a.city.json", cityjson_text(options));
  const auto b = dir.write("b.city.json", cityjson_text(options));
  EXPECT_EQ(helio::test::read_file(a), helio::test::read_file(b));
  auto other = options;
  other.seed = 2;
  EXPECT_NE(cityjson_text(other), helio::test::read_file(a));
}

TEST(SyntheticCity, AreaHeightAndCoverageMatchTheBerlinBuildings) {
  std::vector<fs::path> berlin_files;
  for (const auto& e : fs::directory_iterator(kBerlinDir)) berlin_files.push_back(e.path());
  const Measured berlin = measure(berlin_files);
  ASSERT_EQ(berlin.area_m2.size(), 295u);  // The 295 buildings the generator was fitted to.
  // Coverage: the one complete tile of the sample (the others are parts of tiles).
  const Measured kreuzberg = measure({kBerlinDir / "kreuzberg_3910_5817.gml"});

  helio::test::TempDir dir("helio_synth_");
  const auto options = tested_city();
  const auto file = dir.write("city.city.json", cityjson_text(options));
  const Measured generated = measure({file});
  ASSERT_EQ(generated.area_m2.size(), syn::generate_city(options).size());
  ASSERT_GT(generated.area_m2.size(), 800u);  // Enough for the tolerances below.

  expect_same_distribution(generated.area_m2, berlin.area_m2, "footprint area");
  expect_same_distribution(generated.height_m, berlin.height_m, "height");
  EXPECT_NEAR(generated.coverage, kreuzberg.coverage, 0.03)
      << "Kreuzberg covers " << kreuzberg.coverage;
}

Polygon polygon_of(const syn::SyntheticBuilding& b) {
  Polygon p;
  for (const auto& v : b.footprint) p.push_back(Kernel::Point_2(v.x, v.y));
  return p;
}

TEST(SyntheticCity, NoTwoFootprintsOverlapBruteForceOverAllPairs) {
  const auto buildings = syn::generate_city(tested_city());
  std::vector<Polygon> polygons;
  for (const auto& b : buildings) {
    polygons.push_back(polygon_of(b));
    ASSERT_TRUE(polygons.back().is_simple()) << b.id;
    ASSERT_TRUE(polygons.back().is_counterclockwise_oriented()) << b.id;
  }
  std::size_t touching = 0;
  for (std::size_t i = 0; i < polygons.size(); ++i) {
    for (std::size_t j = i + 1; j < polygons.size(); ++j) {
      // Closed boxes apart: the polygons are apart. Otherwise the exact regularised
      // intersection must have zero area (sharing an edge is allowed: adjoining houses).
      if (!CGAL::do_overlap(polygons[i].bbox(), polygons[j].bbox())) continue;
      ++touching;
      std::vector<CGAL::Polygon_with_holes_2<Kernel>> common;
      CGAL::intersection(polygons[i], polygons[j], std::back_inserter(common));
      Kernel::FT area = 0;
      for (const auto& c : common) area += c.outer_boundary().area();
      EXPECT_EQ(area, 0) << buildings[i].id << " overlaps " << buildings[j].id;
    }
  }
  EXPECT_GT(touching, 100u);  // Adjoining rows exist, so the exact test did run.
}

TEST(SyntheticCity, EveryBuildingOfAGeneratedCityImportsIntoTiles) {
  syn::SyntheticCityOptions options;
  options.seed = 3;
  options.width_m = options.depth_m = 500;
  const auto buildings = syn::generate_city(options);
  ASSERT_GT(buildings.size(), 30u);
  helio::test::TempDir dir("helio_synth_");
  const auto file = dir.write("city.city.json", cityjson_text(options));
  const auto city = dir.path() / "city";
  const auto run =
      helio::test::run_cli("import '" + file.string() + "' --tile-size 250 --resolution 2 --out '" +
                           city.string() + "'");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_EQ(run.err.find("warning"), std::string::npos) << run.err;
  std::ifstream in(city / "city.json");
  const auto manifest = nlohmann::json::parse(in);
  EXPECT_EQ(manifest["crs"], "EPSG:25833");
  std::size_t owned = 0;
  for (const auto& tile : manifest["tiles"]) {
    owned += tile["buildings"].get<std::size_t>();
    std::ifstream meta_in(city / tile["file"].get<std::string>() / "metadata.json");
    const auto meta = nlohmann::json::parse(meta_in);
    EXPECT_TRUE(meta["validation"]["open_buildings"].empty()) << tile["id"];
    EXPECT_EQ(meta["validation"]["degenerate_triangles_dropped"], 0) << tile["id"];
    EXPECT_TRUE(meta["warnings"].empty()) << tile["id"];
  }
  EXPECT_EQ(owned, buildings.size());
  EXPECT_EQ(manifest["tiles"].size(), 4u);  // 500 m in 250 m squares, streets at the edges.
}

}  // namespace
