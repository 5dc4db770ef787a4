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

}  // namespace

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
}

void write_compare_files(const std::filesystem::path& dir, const ScenarioWorld& world,
                         const PlanRequest& req, const std::vector<PlanResult>& results,
                         const std::string& scenario_name) {
  std::filesystem::create_directories(dir);
  json list = json::array();
  for (const auto& r : results) list.push_back(summary_object(r, scenario_name, req.departure));
  write_text_file(dir / "compare.json", list.dump(2) + "\n");
  compare_plot(world, results, req.vehicle).write_svg(dir / "compare.svg");
}

}  // namespace helio::app
