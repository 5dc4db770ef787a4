// The closed loop: vehicle, sensor, perception, control and energy, flown through a world
// with unknown obstacles; the scenario format for it; random scenarios (Monte Carlo). The
// files and plots of a run are written by helio/app/sim_output.hpp.
//
// Modes: `global` tracks the plan of the energy-aware planner blindly; `reactive` flies to
// the goal with the avoidance law and no map (buildings are obstacles it sees); `hybrid` is
// the report's method: plan, pure pursuit, switching laws 1 and 2 with the reactive law
// (docs/avoidance.md).
#pragma once

#include "helio/avoidance/control.hpp"
#include "helio/avoidance/controller.hpp"
#include "helio/avoidance/obstacles.hpp"
#include "helio/avoidance/params.hpp"
#include "helio/planning/scenario.hpp"

#include <Eigen/Core>
#include <nlohmann/json_fwd.hpp>

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace helio::avoidance {

/// A dynamic scenario: a mission scenario (docs/scenarios.md) plus the "avoidance" object
/// (docs/avoidance.md): unknown obstacles and the kinematics, sensor, perception, controller
/// and simulation parameters.
struct DynamicScenario {
  planning::MissionScenario mission;
  std::vector<DynamicObstacle> obstacles;
  KinematicsParams kinematics;
  SensorParams sensor;
  PerceptionParams perception;
  ControllerParams controller;
  SimParams sim;
};

/// Reads a dynamic scenario object (the strict reader of helio/mapping/json_reader.hpp);
/// `source` names it in messages, relative paths are resolved against base_dir. Throws
/// InputError / RangeError naming the file and the field's full path.
DynamicScenario parse_dynamic_scenario(const nlohmann::json& scenario, const std::string& source,
                                       const std::filesystem::path& base_dir);
/// Reads and parses a dynamic scenario file.
DynamicScenario load_dynamic_scenario(const std::filesystem::path& file);

/// How a run ended. Expected outcomes, never exceptions.
enum class SimOutcome { ReachedGoal, Timeout, NoPlan };
const char* to_string(SimOutcome o);

/// One control step of the log.
struct SimStep {
  double t = 0, x = 0, y = 0, z = 0, heading = 0, speed = 0, turn_rate = 0;
  int mode = 0;          ///< 0 tracking, 1 reactive avoidance.
  int sensor = 0;        ///< 1 when a (non-map) obstacle is perceived within sensor range.
  double nearest_m = 0;  ///< True distance to the nearest surface (obstacle or building), m.
  double battery_j = 0;
  bool sunlit = false;
  bool map_guard = false;  ///< The hybrid map guard set the turn rate in this step.
};

/// Ground-truth and estimated obstacle positions for the plots.
struct ObstacleTrace {
  std::string name;
  double radius_m = 0;
  std::vector<Eigen::Vector2d> truth;  ///< Centre every logged frame.
};

/// The result of one run.
struct SimResult {
  SimMode mode = SimMode::Hybrid;
  SimOutcome outcome = SimOutcome::Timeout;
  std::string reason;
  bool reached_goal = false;
  int collisions = 0;                  ///< Collision events (entering an obstacle or a building).
  double min_clearance_m = 0;          ///< Smallest nearest-surface distance over the run, m.
  double min_obstacle_distance_m = 0;  ///< Smallest distance to an unknown obstacle, m.
  double time_s = 0;
  double path_length_m = 0;
  double energy_used_j = 0;   ///< Consumption, J.
  double solar_gained_j = 0;  ///< Harvest before the battery clamp, J.
  double battery_final_j = 0;
  double battery_min_j = 0;
  int replans = 0, avoidance_switches = 0;
  /// Steps where the map is unknown (Occupancy::unknown: outside the mapped volume); no
  /// building is known there, so they are not collisions.
  long steps_outside_map = 0;
  long map_guard_steps = 0;           ///< Steps in which the hybrid map guard turned the vehicle.
  double velocity_error_rms_mps = 0;  ///< Tracked vs true obstacle velocity (confirmed tracks).
  double velocity_error_max_mps = 0;
  std::size_t frames = 0;
  double wall_time_s = 0;  ///< Simulation wall clock (initial plan excluded), s.
  double plan_time_s = 0;  ///< Initial plan wall clock, s.
  std::vector<SimStep> steps;
  std::vector<Eigen::Vector2d> plan;  ///< Initial plan (horizontal), empty for reactive.
  std::vector<ObstacleTrace> obstacles;
  std::vector<std::vector<Eigen::Vector2d>> tracks;  ///< Estimated track centres, per track.
  /// The summary JSON object (keys of docs/avoidance.md).
  nlohmann::json summary_json(const std::string& scenario) const;
};

/// Runs one closed loop. The world is app::load_world(scenario.mission) (planning::prism_world
/// for prism scenes). Throws RangeError for invalid parameters or an obstacle starting on the
/// vehicle (message names it).
SimResult simulate(const DynamicScenario& scenario, const planning::ScenarioWorld& world,
                   SimMode mode);

/// Checks a scenario against its world before flying: start and goal free, obstacles not on
/// the vehicle. Throws RangeError naming the field.
void check_scenario(const DynamicScenario& scenario, const planning::ScenarioWorld& world);

/// A seeded random dynamic scenario over a prism scene (Monte Carlo): 3 to 6 known prisms,
/// 1 to 3 unknown static and 1 to 3 moving obstacles, some crossing the straight route.
DynamicScenario random_scenario(std::uint64_t seed);

/// Monte Carlo statistics for one mode.
struct MonteCarloStats {
  SimMode mode = SimMode::Hybrid;
  int runs = 0, collided = 0, reached = 0, no_plan = 0;
  double mean_energy_j = 0, mean_time_s = 0;  ///< Over runs that reached the goal.
  std::vector<std::uint64_t> collided_seeds;  ///< Seeds of the runs with a collision.
  std::vector<std::uint64_t> missed_seeds;    ///< Seeds of the runs that did not reach the goal.
};
/// Runs `n` random scenarios with seeds seed, seed+1, ... in each mode.
std::vector<MonteCarloStats> monte_carlo(int n, std::uint64_t seed,
                                         const std::vector<SimMode>& modes);

}  // namespace helio::avoidance
