#include "helio/app/plan_output.hpp"

#include "helio/app/plan_plots.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/mapping/files.hpp"
#include "helio/mapping/georeference.hpp"
#include "helio/shadow/time.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

namespace helio::app {

using namespace helio::planning;

namespace {

using nlohmann::json;

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", v);
  return b;
}

json summary_object(const PlanResult& r, const std::string& scenario, shadow::UtcTime dep) {
  return planning::summary_json(r, scenario, dep);
}

// The shadow-passage plot: the shadow each path meets, at its altitude and at its time.
constexpr int kPassageGridCells = 240;     ///< Shadow cells along the map's longer side.
constexpr double kPassageCorridorM = 120;  ///< Shadow drawn within this distance of the path.
constexpr double kPassageSampleM = 2;      ///< Spacing of the path samples, m.
constexpr double kPassagePanelPx = 430;    ///< Largest frame height of each map panel.
const plot::Colour kPassageShadow{0.2, 0.2, 0.45};
const plot::Colour kPassageSunlit{0.902, 0.624, 0.0};
const plot::Colour kPassageShaded{0.35, 0.0, 0.55};

/// A point of the path at uniform progress along each segment (the energy model's rule,
/// energy.hpp): position and time since departure.
struct PathSample {
  Eigen::Vector3d p;
  double t_s;
};

std::vector<PathSample> sample_path(const PlanResult& r) {
  std::vector<PathSample> out;
  for (std::size_t i = 0; i + 1 < r.path.size(); ++i) {
    const auto& a = r.path[i];
    const auto& b = r.path[i + 1];
    const int n = std::max(1, int(std::ceil((b.position - a.position).norm() / kPassageSampleM)));
    for (int k = 0; k < n; ++k) {
      const double u = double(k) / n;
      out.push_back(
          {a.position + u * (b.position - a.position), a.time_s + u * (b.time_s - a.time_s)});
    }
  }
  if (!r.path.empty()) out.push_back({r.path.back().position, r.path.back().time_s});
  return out;
}

/// Shaded cells of a grid over the map within the corridor of the path: each cell is asked
/// Environment::sunlit at its centre, at the altitude of the nearest path sample and at the
/// time the vehicle is there (departure + that sample's time). Returns the cells as rings.
std::vector<std::vector<Eigen::Vector2d>> passage_shadow(const ScenarioWorld& world,
                                                         const std::vector<PathSample>& samples,
                                                         shadow::UtcTime departure) {
  const auto b = world.env->bounds();
  const double cell = std::max(b.sizes().x(), b.sizes().y()) / kPassageGridCells;
  const int nx = std::max(1, int(std::ceil(b.sizes().x() / cell)));
  const int ny = std::max(1, int(std::ceil(b.sizes().y() / cell)));
  std::vector<std::vector<Eigen::Vector2d>> rings;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const Eigen::Vector2d c(b.min().x() + (i + 0.5) * cell, b.min().y() + (j + 0.5) * cell);
      double best = kPassageCorridorM * kPassageCorridorM;
      const PathSample* near = nullptr;
      for (const auto& s : samples) {
        const double d2 = (s.p.head<2>() - c).squaredNorm();
        if (d2 <= best) {
          best = d2;
          near = &s;
        }
      }
      if (!near) continue;
      const Eigen::Vector3d q(c.x(), c.y(), near->p.z());
      if (world.env->sunlit(q, shadow::UtcTime{departure.unix_s + near->t_s})) continue;
      const double x0 = c.x() - cell / 2, x1 = c.x() + cell / 2;
      const double y0 = c.y() - cell / 2, y1 = c.y() + cell / 2;
      rings.push_back({{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}});
    }
  return rings;
}

/// One map panel: the shadow met by r, the buildings, r's legs coloured sunlit / shaded by its
/// waypoints' sunlit flags (evaluate_path's), start and goal.
void passage_panel(plot::Figure& fig, const ScenarioWorld& world, const PlanResult& r,
                   shadow::UtcTime departure) {
  char label[200];
  std::snprintf(label, sizeof label,
                "x east (m); %s: %.1f s, net %.0f J, %.1f s in shadow, battery min %.0f J%s",
                r.planner.c_str(), r.metrics.flight_time_s, r.metrics.net_energy_j,
                r.metrics.time_in_shadow_s, r.metrics.battery_min_j,
                r.metrics.feasible ? "" : " (infeasible)");
  auto& p = fig.add_panel(label, "y north (m)", kPassagePanelPx);
  p.set_range(plot::ground_range(world));
  p.set_equal_aspect(true);
  p.polygons(passage_shadow(world, sample_path(r), departure), kPassageShadow, 0.45, std::nullopt,
             "shadow at the vehicle's altitude when it passes");
  plot::draw_buildings(p, world);
  for (std::size_t i = 1; i < r.path.size(); ++i) {
    const bool lit = r.path[i - 1].sunlit && r.path[i].sunlit;
    p.polyline({r.path[i - 1].position.head<2>(), r.path[i].position.head<2>()},
               {lit ? kPassageSunlit : kPassageShaded, 3}, lit ? "leg sunlit" : "leg shaded");
  }
  p.markers({r.path.front().position.head<2>()}, plot::Marker::Circle, plot::kBlack,
            plot::kMarkerPx, "start");
  p.markers({r.path.back().position.head<2>()}, plot::Marker::Square, plot::kBlack, plot::kMarkerPx,
            "goal");
}

}  // namespace

plot::Figure shadow_passage_plot(const ScenarioWorld& world, const std::vector<PlanResult>& results,
                                 const VehicleParams& vehicle, shadow::UtcTime departure) {
  plot::Figure fig("Shadows met on the way (departure " + shadow::format_iso8601(departure) + ")",
                   plot::kMapFigureWidthPx);
  for (const auto& r : results)
    if (r.status == PlanStatus::Found && r.path.size() >= 2)
      passage_panel(fig, world, r, departure);
  auto& bat = fig.add_panel("time since departure (s)", "battery (J)", 260);
  bat.hline(vehicle.battery_min_j, {plot::kGrey, 1, true}, "E_min");
  bat.hline(vehicle.battery_capacity_j, {plot::kGrey, 1, true}, "capacity");
  for (std::size_t i = 0; i < results.size(); ++i) {
    std::vector<Eigen::Vector2d> e;
    for (const auto& w : results[i].path) e.emplace_back(w.time_s, w.battery_j);
    bat.polyline(e, {plot::palette(i), 2}, results[i].planner);
  }
  // The shaded legs on the battery curves: where the battery falls at the full cruise power.
  for (const auto& r : results)
    for (std::size_t k = 1; k < r.path.size(); ++k)
      if (!(r.path[k - 1].sunlit && r.path[k].sunlit))
        bat.polyline({{r.path[k - 1].time_s, r.path[k - 1].battery_j},
                      {r.path[k].time_s, r.path[k].battery_j}},
                     {kPassageShaded, 4}, "leg shaded");
  return fig;
}

void write_text_file(const std::filesystem::path& file, const std::string& text) {
  if (file.has_parent_path()) std::filesystem::create_directories(file.parent_path());
  write_file_atomically(file, [&](const std::filesystem::path& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    out << text;
    if (!out) throw InputError(file.string() + ": cannot write");
  });
}

std::string path_geojson(const PlanResult& r, const ScenarioWorld& world,
                         shadow::UtcTime departure) {
  json coords = json::array(), times = json::array(), battery = json::array(), lit = json::array();
  std::optional<mapping::Georeference> geo;
  if (world.origin) geo.emplace("EPSG:4326", *world.origin);
  for (const auto& w : r.path) {
    if (geo) {
      const auto g = geo->local_to_geographic(w.position);
      coords.push_back({g.lon_deg, g.lat_deg, g.h_m});
    } else {
      coords.push_back({w.position.x(), w.position.y(), w.position.z()});
    }
    times.push_back(w.time_s);
    battery.push_back(w.battery_j);
    lit.push_back(w.sunlit);
  }
  json props = {{"planner", r.planner},
                {"status", to_string(r.status)},
                {"objective", to_string(r.objective)},
                {"departure", shadow::format_iso8601(departure)},
                {"frame", geo ? "longitude, latitude (degrees, WGS 84 / EPSG:4326), height (m) in "
                                "the city's vertical datum (origin height + local z)"
                              : "local ENU metres [x east, y north, z up] (synthetic scene, "
                                "no georeference; not WGS84)"},
                {"time_s", times},
                {"battery_j", battery},
                {"sunlit", lit}};
  if (geo)
    props["origin"] = {{"lat_deg", world.origin->lat_deg},
                       {"lon_deg", world.origin->lon_deg},
                       {"h_m", world.origin->h_m}};
  json fc = {
      {"type", "FeatureCollection"},
      {"features", json::array({{{"type", "Feature"},
                                 {"geometry", {{"type", "LineString"}, {"coordinates", coords}}},
                                 {"properties", props}}})}};
  return fc.dump(1) + "\n";
}

std::string path_csv(const PlanResult& r) {
  std::ostringstream s;
  s.precision(10);
  s << "t,x,y,z,battery,sunlit,power\n";
  for (const auto& w : r.path)
    s << w.time_s << "," << w.position.x() << "," << w.position.y() << "," << w.position.z() << ","
      << w.battery_j << "," << (w.sunlit ? 1 : 0) << "," << w.solar_power_w << "\n";
  return s.str();
}

std::string compare_table(const std::vector<PlanResult>& results) {
  std::ostringstream s;
  char line[200];
  std::snprintf(line, sizeof line, "%-16s %-17s %9s %10s %9s %11s\n", "planner", "status", "time s",
                "energy J", "feasible", "planning ms");
  s << line;
  for (const auto& r : results) {
    const bool found = r.status == PlanStatus::Found;
    std::snprintf(line, sizeof line, "%-16s %-17s %9s %10s %9s %11.1f\n", r.planner.c_str(),
                  to_string(r.status), found ? num(r.metrics.flight_time_s).c_str() : "-",
                  found ? num(r.metrics.net_energy_j).c_str() : "-",
                  found ? (r.metrics.feasible ? "yes" : "no") : "-", r.planning_time_ms);
    s << line;
  }
  return s.str();
}

void write_plan_files(const std::filesystem::path& dir, const ScenarioWorld& world,
                      const PlanRequest& req, const PlanResult& r,
                      const std::string& scenario_name) {
  std::filesystem::create_directories(dir);
  write_text_file(dir / "path.geojson", path_geojson(r, world, req.departure));
  write_text_file(dir / "path.csv", path_csv(r));
  write_text_file(dir / "summary.json",
                  summary_json(r, scenario_name, req.departure).dump(2) + "\n");
  top_view_plot(world, {r}, req.departure, true).write_svg(dir / "top_view.svg");
  side_view_plot(world, r, req.vehicle).write_svg(dir / "side_view.svg");
  timeline_plot(r, req.vehicle).write_svg(dir / "timeline.svg");
  if (r.status == PlanStatus::Found) {
    const auto passage = shadow_passage_plot(world, {r}, req.vehicle, req.departure);
    passage.write_svg(dir / "shadow_passage.svg");
    passage.write_png(dir / "shadow_passage.png");
  }
}

void write_compare_files(const std::filesystem::path& dir, const ScenarioWorld& world,
                         const PlanRequest& req, const std::vector<PlanResult>& results,
                         const std::string& scenario_name) {
  std::filesystem::create_directories(dir);
  json list = json::array();
  for (const auto& r : results) list.push_back(summary_object(r, scenario_name, req.departure));
  write_text_file(dir / "compare.json", list.dump(2) + "\n");
  compare_plot(world, results, req.vehicle).write_svg(dir / "compare.svg");
  // The energy-aware planners beside the shortest path: what the shade costs.
  std::vector<PlanResult> shown;
  for (const char* name : {"energy_optimal", "time_optimal", "astar"})
    for (const auto& r : results)
      if (r.planner == name && r.status == PlanStatus::Found) shown.push_back(r);
  if (!shown.empty()) {
    const auto passage = shadow_passage_plot(world, shown, req.vehicle, req.departure);
    passage.write_svg(dir / "compare_shadows.svg");
    passage.write_png(dir / "compare_shadows.png");
  }
}

}  // namespace helio::app
