#include "helio/app/plan_plots.hpp"

#include "helio/shadow/time.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace helio::app {

using namespace helio::planning;

namespace {

constexpr double kProfileHeightPx = 230;
constexpr int kShadowGridCells = 120;          ///< Cells along the longer side of the map.
constexpr int kRoofProfileSamples = 300;       ///< Samples along the path in the side view.
constexpr double kSkyAboveBandFraction = 0.1;  ///< Side view: room above the band's top.

const plot::Colour kShadowFill{0.2, 0.2, 0.4};
const plot::Colour kSunlit{0.902, 0.624, 0.0};
const plot::Colour kShaded{0.15, 0.15, 0.3};
const plot::Colour kRed{0.8, 0.1, 0.1};
const plot::Colour kGreen{0.1, 0.55, 0.2};

std::string num(double v, int decimals = 1) {
  char b[32];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  return b;
}

std::vector<Eigen::Vector2d> ground_track(const PlanResult& r) {
  std::vector<Eigen::Vector2d> out;
  for (const auto& w : r.path) out.emplace_back(w.position.x(), w.position.y());
  return out;
}

std::string path_label(const PlanResult& r) {
  if (r.path.empty()) return r.planner + " (" + to_string(r.status) + ")";
  return r.planner + " (" + num(r.metrics.flight_time_s, 0) + " s, " +
         num(r.metrics.net_energy_j, 0) + " J)";
}

/// Cells in shadow at departure on a grid at the path's mean altitude, as rings.
void draw_shadow(plot::Panel& panel, const ScenarioWorld& world, const PlanResult& first,
                 shadow::UtcTime departure) {
  const auto b = world.env->bounds();
  double z = 0;
  for (const auto& w : first.path) z += w.position.z();
  z /= double(first.path.size());
  const double cell = std::max(b.sizes().x(), b.sizes().y()) / kShadowGridCells;
  const int nx = std::max(1, int(std::ceil(b.sizes().x() / cell)));
  const int ny = std::max(1, int(std::ceil(b.sizes().y() / cell)));
  std::vector<Eigen::Vector3d> pts;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i)
      pts.emplace_back(b.min().x() + (i + 0.5) * cell, b.min().y() + (j + 0.5) * cell, z);
  const auto lit = world.env->sunlit_batch(pts, departure);
  std::vector<std::vector<Eigen::Vector2d>> rings;
  for (std::size_t k = 0; k < pts.size(); ++k) {
    if (lit[k]) continue;
    const double x0 = pts[k].x() - cell / 2, x1 = pts[k].x() + cell / 2;
    const double y0 = pts[k].y() - cell / 2, y1 = pts[k].y() + cell / 2;
    rings.push_back({{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}});
  }
  panel.polygons(std::move(rings), kShadowFill, 0.3, std::nullopt,
                 "shadow at z = " + num(z) + " m, " + shadow::format_iso8601(departure));
}

void draw_paths(plot::Panel& panel, const std::vector<PlanResult>& results) {
  for (std::size_t i = 0; i < results.size(); ++i)
    panel.polyline(ground_track(results[i]), {plot::palette(i), 2.2}, path_label(results[i]));
  for (const auto& r : results)
    if (!r.path.empty()) {
      panel.markers({ground_track(r).front()}, plot::Marker::Circle, plot::kBlack, plot::kMarkerPx,
                    "start");
      panel.markers({ground_track(r).back()}, plot::Marker::Square, plot::kBlack, plot::kMarkerPx,
                    "goal");
    }
}

/// Highest occupied point under the path, sampled along its length: (distance, z) pairs.
std::vector<Eigen::Vector2d> roof_profile(const ScenarioWorld& world, const PlanResult& r,
                                          const std::vector<double>& dist, double ztop) {
  const auto b = world.env->bounds();
  const double total = dist.back();
  const double dz = std::max(0.5, (ztop - b.min().z()) / 200);
  std::vector<Eigen::Vector2d> roof{{0, b.min().z()}};
  std::size_t seg = 0;
  for (int k = 0; k <= kRoofProfileSamples; ++k) {
    const double d = total * k / kRoofProfileSamples;
    while (seg + 2 < dist.size() && dist[seg + 1] < d) ++seg;
    const double len = dist[seg + 1] - dist[seg];
    const double u = len > 0 ? std::clamp((d - dist[seg]) / len, 0.0, 1.0) : 0.0;
    const Eigen::Vector3d p =
        r.path[seg].position + u * (r.path[seg + 1].position - r.path[seg].position);
    double h = b.min().z();
    for (double z = ztop - dz / 2; z > b.min().z(); z -= dz) {
      const Eigen::Vector3d q(p.x(), p.y(), z);
      if (b.contains(q) && world.env->occupied(q)) {
        h = z;
        break;
      }
    }
    roof.emplace_back(d, h);
  }
  roof.emplace_back(total, b.min().z());
  return roof;
}

}  // namespace

plot::Figure top_view_plot(const ScenarioWorld& world, const std::vector<PlanResult>& results,
                           shadow::UtcTime departure, bool draw_shadows) {
  plot::Figure fig(draw_shadows ? "Top view, shadow at departure" : "Top view",
                   plot::kMapFigureWidthPx);
  auto& p = plot::map_panel(fig, plot::ground_range(world));
  if (draw_shadows && !results.empty() && !results.front().path.empty())
    draw_shadow(p, world, results.front(), departure);
  plot::draw_buildings(p, world);
  draw_paths(p, results);
  return fig;
}

plot::Figure side_view_plot(const ScenarioWorld& world, const PlanResult& r,
                            const VehicleParams& vehicle) {
  plot::Figure fig("Side view: altitude along the path (" + r.planner + ")");
  auto& p = fig.add_panel("distance along the path (m)", "z (m, local)", 380);
  const auto b = world.env->bounds();
  std::vector<double> dist{0};
  for (std::size_t i = 1; i < r.path.size(); ++i)
    dist.push_back(dist.back() + (r.path[i].position - r.path[i - 1].position).norm());
  const double total = std::max(1.0, dist.back());
  double zpath = vehicle.z_max_m;
  for (const auto& w : r.path) zpath = std::max(zpath, w.position.z());
  // Up to the band's top (or the path's, if higher) plus some sky; buildings above it are cut.
  const double ztop = std::min(b.max().z(), zpath + kSkyAboveBandFraction * (zpath - b.min().z()));
  double zlow = ztop;
  std::vector<Eigen::Vector2d> roof;
  if (r.path.size() >= 2) roof = roof_profile(world, r, dist, ztop);
  for (const auto& q : roof) zlow = std::min(zlow, q.y());
  if (roof.empty()) zlow = b.min().z();
  p.set_range({0, total, zlow, ztop});
  if (!roof.empty())
    p.polygons({roof}, plot::kBuildingFill, 1.0, plot::Stroke{plot::kBuildingEdge, 0.8},
               "roofs under the path");
  p.hline(vehicle.z_min_m, {plot::kGrey, 1, true}, "z_min");
  p.hline(vehicle.z_max_m, {plot::kGrey, 1, true}, "z_max");
  for (std::size_t i = 1; i < r.path.size(); ++i) {
    const bool lit = r.path[i - 1].sunlit && r.path[i].sunlit;
    p.polyline({{dist[i - 1], r.path[i - 1].position.z()}, {dist[i], r.path[i].position.z()}},
               {lit ? kSunlit : kShaded, 3}, lit ? "path, sunlit" : "path, shaded");
  }
  return fig;
}

plot::Figure timeline_plot(const PlanResult& r, const VehicleParams& v) {
  plot::Figure fig("Battery and solar power over time (" + r.planner + ")");
  std::vector<Eigen::Vector2d> battery, power;
  for (const auto& w : r.path) {
    battery.emplace_back(w.time_s, w.battery_j);
    power.emplace_back(w.time_s, w.solar_power_w);
  }
  const double tmax = r.path.empty() ? 1.0 : std::max(1.0, r.path.back().time_s);
  auto& b = fig.add_panel("time since departure (s)", "battery (J)", 300);
  b.polyline(battery, {plot::palette(1), 2}, "battery");
  b.hline(v.battery_min_j, {kRed, 1, true}, "E_min " + num(v.battery_min_j, 0) + " J");
  b.hline(v.battery_capacity_j, {kGreen, 1, true},
          "capacity " + num(v.battery_capacity_j, 0) + " J");
  double bmin = 0;
  for (const auto& w : r.path) bmin = std::min(bmin, w.battery_j);
  b.set_range({0, tmax, bmin, 1.08 * v.battery_capacity_j});
  auto& s = fig.add_panel("time since departure (s)", "solar power (W)", 180);
  s.polyline(power, {kSunlit, 1.8}, "harvested solar power");
  double pmax = 1;
  for (const auto& w : r.path) pmax = std::max(pmax, w.solar_power_w);
  s.set_range({0, tmax, 0, 1.1 * pmax});
  return fig;
}

plot::Figure compare_plot(const ScenarioWorld& world, const std::vector<PlanResult>& results,
                          const VehicleParams& v) {
  plot::Figure fig("Planners compared: plan view, altitude and battery", plot::kMapFigureWidthPx);
  auto& top = plot::world_map_panel(fig, world);
  draw_paths(top, results);
  auto& alt = fig.add_panel("time since departure (s)", "altitude z (m, local)", kProfileHeightPx);
  alt.hline(v.z_min_m, {plot::kGrey, 1, true}, "z_min");
  alt.hline(v.z_max_m, {plot::kGrey, 1, true}, "z_max");
  for (std::size_t i = 0; i < results.size(); ++i) {
    std::vector<Eigen::Vector2d> z;
    for (const auto& w : results[i].path) z.emplace_back(w.time_s, w.position.z());
    alt.polyline(z, {plot::palette(i), 2}, results[i].planner);
  }
  auto& bat = fig.add_panel("time since departure (s)", "battery (J)", kProfileHeightPx);
  bat.hline(v.battery_min_j, {kRed, 1, true}, "E_min");
  bat.hline(v.battery_capacity_j, {kGreen, 1, true}, "capacity");
  for (std::size_t i = 0; i < results.size(); ++i) {
    std::vector<Eigen::Vector2d> e;
    for (const auto& w : results[i].path) e.emplace_back(w.time_s, w.battery_j);
    bat.polyline(e, {plot::palette(i), 2}, results[i].planner);
  }
  return fig;
}

}  // namespace helio::app
