// What `helio plan` writes: the path as GeoJSON and CSV, the summary, and the SVG plots of
// plan_plots.hpp (top view with buildings, shadow at departure and the path; side view; battery
// and solar power over time; the comparison of several planners). summary.json is
// planning::summary_json (plan.hpp), which the server's plan method answers too.
#pragma once

#include "helio/app/plot.hpp"
#include "helio/planning/plan.hpp"
#include "helio/planning/scenario.hpp"

#include <filesystem>
#include <string>
#include <vector>

namespace helio::app {

/// GeoJSON FeatureCollection with one LineString: [lon, lat, h] (degrees; metres in the city's
/// vertical datum) via Georeference("EPSG:4326", origin) when the world is georeferenced, else
/// local [x, y, z] metres, said in properties.frame. Properties carry planner, status and the
/// per-vertex time, battery and sunlit arrays.
std::string path_geojson(const planning::PlanResult& result, const planning::ScenarioWorld& world,
                         shadow::UtcTime departure);

/// CSV with header "t,x,y,z,battery,sunlit,power": s, local m, J, 0/1, W; one row a vertex.
std::string path_csv(const planning::PlanResult& result);

/// Text table "planner  status  time s  energy J  feasible" (energy = net, the report's cost).
std::string compare_table(const std::vector<planning::PlanResult>& results);

/// Writes path.geojson, path.csv, summary.json, top_view.svg, side_view.svg, timeline.svg
/// and, for a found path, shadow_passage.svg/.png (shadow_passage_plot) into dir (created),
/// each atomically.
void write_plan_files(const std::filesystem::path& dir, const planning::ScenarioWorld& world,
                      const planning::PlanRequest& request, const planning::PlanResult& result,
                      const std::string& scenario_name);

/// Writes compare.json (a list of summaries), compare.svg (compare_plot) and
/// compare_shadows.svg/.png (shadow_passage_plot of energy_optimal, time_optimal and astar,
/// those found) into dir.
void write_compare_files(const std::filesystem::path& dir, const planning::ScenarioWorld& world,
                         const planning::PlanRequest& request,
                         const std::vector<planning::PlanResult>& results,
                         const std::string& scenario_name);

/// Top views of the shadow each path meets (one map panel per found path, then battery against
/// time for all): the buildings; the shaded cells of a grid (the map's longer side in 240
/// cells) within 120 m of the path, each asked Environment::sunlit at its centre, at the
/// altitude of the nearest point of the path and at the time the vehicle is there (departure
/// + elapsed, uniform progress along each segment); the path's legs coloured sunlit / shaded
/// by its waypoints' sunlit flags; start and goal. Legend entry of the shadow layer: "shadow
/// at the vehicle's altitude when it passes".
plot::Figure shadow_passage_plot(const planning::ScenarioWorld& world,
                                 const std::vector<planning::PlanResult>& results,
                                 const planning::VehicleParams& vehicle, shadow::UtcTime departure);

/// Writes text to a file atomically (temporary sibling, then rename); creates parent dirs.
void write_text_file(const std::filesystem::path& file, const std::string& text);

}  // namespace helio::app
