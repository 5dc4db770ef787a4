// The sliding-mode reactive baseline of the report's privacy comparison (report.tex,
// "Privacy-Aware Navigation of a UAV": the privacy-aware DP against A*, RRT and the reactive
// law of Savkin & Wang 2013): the avoidance layer's reactive mode (pure pursuit to the goal +
// the reactive law, no map) flies from start to goal with the privacy regions' no-fly cores
// (spheres of radius c1 about each centre) as the unknown obstacles it senses and avoids; the
// flown trajectory is scored with the planners' privacy cost (planning::evaluate_path with the
// scene's PrivacyModel).
#pragma once

#include "helio/avoidance/simulator.hpp"
#include "helio/planning/scenario.hpp"

#include <Eigen/Core>

#include <filesystem>
#include <string>
#include <vector>

namespace helio::avoidance {

/// The reactive flight through a privacy scene and its privacy cost.
struct PrivacyBaseline {
  SimResult flight;                         ///< The closed-loop run (mode reactive).
  std::vector<Eigen::Vector3d> trajectory;  ///< Flown positions every control step, m.
  /// sum_j int F_j dt, s, of the flown polyline under planning::evaluate_path (timed at the
  /// cruise speed, as every planner path is): the number compared with the planners.
  double privacy_cost_s = 0;
  /// The same integral over the flight's own clock (trapezoid per control step; the reactive
  /// law changes speed), s.
  double privacy_cost_flown_s = 0;
  double path_length_m = 0;  ///< Of the flown polyline, m.
  double flight_time_s = 0;  ///< evaluate_path's time at cruise speed, s.
  /// Smallest E_j - c1 over the flight (negative: inside a no-fly core), m.
  double min_no_fly_margin_m = 0;
  bool entered_no_fly = false;  ///< PrivacyModel::no_fly at some step.
};

/// The dynamic scenario of the baseline: the mission scenario (it must have a "privacy"
/// object, else RangeError naming the file), one static sphere obstacle of radius c1 per
/// privacy centre, altitude = the mission start's z. The sensor's vertical fan is narrowed
/// to 10 deg: the privacy scenes fly 10 m above the ground and the map-less reactive mode
/// would take the ground seen by a 30 deg fan (within 37 m) for an obstacle.
DynamicScenario privacy_baseline_scenario(const planning::MissionScenario& mission);

/// Flies the reactive baseline through the scene of `mission` (world from load_world) with
/// the avoidance layer's default parameters (privacy_baseline_scenario).
PrivacyBaseline fly_privacy_baseline(const planning::MissionScenario& mission,
                                     const planning::ScenarioWorld& world);
/// The same with a baseline scenario changed by the caller (parameter studies); its
/// mission must have the privacy model (RangeError otherwise).
PrivacyBaseline fly_privacy_baseline(const DynamicScenario& scenario,
                                     const planning::ScenarioWorld& world);

}  // namespace helio::avoidance
