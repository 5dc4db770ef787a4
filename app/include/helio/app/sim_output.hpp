// What `helio simulate` writes: the per-step CSV, the summary JSON and the SVG plots
// (sim_plots.hpp) of a closed loop run (avoidance/simulator.hpp), and the comparison of several
// modes.
#pragma once

#include "helio/avoidance/simulator.hpp"
#include "helio/planning/scenario.hpp"

#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>
#include <vector>

namespace helio::app {

/// Most sensor returns a replay keeps over a whole run (replay_json).
inline constexpr std::size_t kReplayMaxDetections = 20000;

/// The replay of a run for the web viewer (docs/protocol.md, "GET /api/replay"), local ENU
/// metres of the scenario's world: every step (time, position, heading from true north
/// eastward in degrees, mode, battery, sunlit, the sensor's returns in that step), the unknown
/// obstacles' true tracks, the mode switches, the outcome and the initial plan. The returns are
/// those of the run's own sensor frames, scanned again with the run's seed (the sensor is
/// deterministic given it): those off the known map as perception keeps them (every return in
/// reactive mode, which has no map), evenly thinned to at most kReplayMaxDetections in all.
nlohmann::json replay_json(const avoidance::DynamicScenario& scenario,
                           const planning::ScenarioWorld& world, const avoidance::SimResult& r,
                           const std::string& scenario_name);

/// Writes steps.csv, summary.json, replay.json, top_view.svg, timeline.svg into dir
/// (atomically).
void write_sim_files(const std::filesystem::path& dir, const avoidance::DynamicScenario& scenario,
                     const planning::ScenarioWorld& world, const avoidance::SimResult& r,
                     const std::string& scenario_name);
/// Writes compare.json (list of summaries), compare.txt (the table) and compare.svg
/// (sim_compare_plot; the controller gives its distance levels).
void write_compare(const std::filesystem::path& dir, const planning::ScenarioWorld& world,
                   const std::vector<avoidance::SimResult>& results,
                   const std::string& scenario_name, const avoidance::ControllerParams& controller);
/// "mode  outcome  goal  collisions  min clearance m  time s  energy J  solar J  battery J".
std::string compare_table(const std::vector<avoidance::SimResult>& results);

}  // namespace helio::app
