// Prints the building statistics of real CityGML / CityJSON files that the synthetic city
// generator (bench/synthetic/synthetic_city.hpp) is fitted to: footprint area, height, the
// ground height, the fraction of the sample's bounding box that buildings cover, and the
// distance from each building to its nearest neighbour, with log-normal fits (mean and standard
// deviation of the natural logarithm) of area and height.
//
//   build/bench/fit_city_statistics assets/cities/berlin/*.gml
//
// A building is a Building with all its BuildingParts. Its footprint area is half the sum of
// the horizontal projections of its triangles (a closed solid without overhangs covers its
// footprint twice, by roof and by ground surface; walls project to nothing); its height is
// its highest vertex minus its lowest.
#include "helio/mapping/importers.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <string>
#include <vector>

namespace {

struct Stats {
  double area_m2 = 0;
  double zmin = std::numeric_limits<double>::infinity();
  double zmax = -std::numeric_limits<double>::infinity();
  Eigen::Vector2d lo{std::numeric_limits<double>::infinity(),
                     std::numeric_limits<double>::infinity()};
  Eigen::Vector2d hi = -lo;
};

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const auto i = static_cast<std::size_t>(pos);
  const double f = pos - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

void print_row(const char* name, const std::vector<double>& v) {
  double sum = 0, sum2 = 0;
  for (const double x : v) sum += std::log(x);
  const double mu = sum / static_cast<double>(v.size());
  for (const double x : v) sum2 += (std::log(x) - mu) * (std::log(x) - mu);
  const double sigma = std::sqrt(sum2 / static_cast<double>(v.size() - 1));
  std::printf(
      "%-22s n %zu  min %.1f  q25 %.1f  median %.1f  q75 %.1f  q90 %.1f  max %.1f  "
      "lognormal mu %.3f sigma %.3f\n",
      name, v.size(), quantile(v, 0), quantile(v, 0.25), quantile(v, 0.5), quantile(v, 0.75),
      quantile(v, 0.9), quantile(v, 1), mu, sigma);
  std::printf("  quantiles at 0, 5, ..., 100 %%:");
  for (int k = 0; k <= 20; ++k) std::printf(" %.1f,", quantile(v, k / 20.0));
  std::printf("\n");
}

}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, Stats> buildings;
  for (int a = 1; a < argc; ++a) {
    const auto model = helio::mapping::read_city_file(argv[a], {});
    for (const auto& b : model.buildings) {
      Stats& s = buildings[b.parent_id.empty() ? b.id : b.parent_id];
      for (const auto& t : b.triangles) {
        const Eigen::Vector3d& p = b.vertices[t[0]];
        const Eigen::Vector3d& q = b.vertices[t[1]];
        const Eigen::Vector3d& r = b.vertices[t[2]];
        s.area_m2 +=
            0.25 * std::abs((q.x() - p.x()) * (r.y() - p.y()) - (r.x() - p.x()) * (q.y() - p.y()));
      }
      for (const auto& v : b.vertices) {
        s.zmin = std::min(s.zmin, v.z());
        s.zmax = std::max(s.zmax, v.z());
        s.lo = s.lo.cwiseMin(v.head<2>());
        s.hi = s.hi.cwiseMax(v.head<2>());
      }
    }
  }
  std::vector<double> area, height, ground, nearest;
  Eigen::Vector2d lo = buildings.begin()->second.lo, hi = buildings.begin()->second.hi;
  double total_area = 0;
  for (const auto& [id, s] : buildings) {
    area.push_back(s.area_m2);
    height.push_back(s.zmax - s.zmin);
    ground.push_back(s.zmin);
    total_area += s.area_m2;
    lo = lo.cwiseMin(s.lo);
    hi = hi.cwiseMax(s.hi);
  }
  // Nearest neighbour: the gap between bounding boxes (0 when they touch or overlap).
  for (const auto& [id, s] : buildings) {
    double best = std::numeric_limits<double>::infinity();
    for (const auto& [jd, t] : buildings) {
      if (jd == id) continue;
      const double dx = std::max({0.0, t.lo.x() - s.hi.x(), s.lo.x() - t.hi.x()});
      const double dy = std::max({0.0, t.lo.y() - s.hi.y(), s.lo.y() - t.hi.y()});
      best = std::min(best, std::hypot(dx, dy));
    }
    nearest.push_back(best + 1e-3);
  }
  print_row("footprint area (m^2)", area);
  print_row("height (m)", height);
  print_row("ground z (m)", ground);
  print_row("nearest gap (m)", nearest);
  const double box = (hi.x() - lo.x()) * (hi.y() - lo.y());
  std::printf(
      "bounding box %.0f x %.0f m, %.3f km^2, %zu buildings, %.0f per km^2, "
      "coverage %.3f\n",
      hi.x() - lo.x(), hi.y() - lo.y(), box / 1e6, buildings.size(),
      static_cast<double>(buildings.size()) / (box / 1e6), total_area / box);
  return 0;
}
