// Parameters of the avoidance layer: one plain struct per component, defaults in one place.
//
// Defaults follow the parameter table of the report's section "A Hybrid Approach for
// Navigation of a Solar-powered UAV in a Dynamic Urban Environment" (report.tex, Table
// "Parameters Used in the Simulation of Section 5"): v = 12 m/s, v_max = 20 m/s, z = 100 m,
// alpha_safe = 40 deg, L = 20 m, P(v) = 30 W, E_Batt = 750 J. Values the report does not give
// (u_max, D, Theta, sensor, filters) are chosen here and listed in docs/avoidance.md.
#pragma once

#include "helio/mapping/units.hpp"

#include <cstdint>
#include <numbers>
#include <string>

namespace helio::avoidance {

/// Unicycle kinematics of the report (x' = v cos th, y' = v sin th, th' = u) and its limits.
struct KinematicsParams {
  double speed_mps = 12.0;  ///< Cruise speed v while tracking, m/s.
  double v_min_mps = 2.0;   ///< Lowest speed, m/s, > 0 (the report: 0 < v).
  double v_max_mps = 20.0;  ///< Highest speed v_max, m/s, >= speed.
  double u_max_rad_s =
      deg_to_rad(120);         ///< Turn-rate bound u_max, rad/s (report Fig.: +-120 deg/s).
  double altitude_m = 100.0;   ///< Fixed flight altitude z, local m.
  double body_radius_m = 0.5;  ///< Vehicle radius used for collisions, m.
  void validate(const std::string& where) const;
};

/// Forward-looking range sensor (depth camera / lidar), rays on a regular angular grid.
struct SensorParams {
  double range_m = 60.0;               ///< Maximum range R_sensor, m, > 0.
  double h_fov_rad = deg_to_rad(120);  ///< Horizontal field of view, rad (120 deg), (0, 2 pi].
  double v_fov_rad = deg_to_rad(30);   ///< Vertical field of view, rad (30 deg), [0, pi).
  int h_rays = 96;                     ///< Rays across h_fov, >= 1.
  int v_rays = 12;                     ///< Rays across v_fov, >= 1 (1152 rays a frame by default).
  double rate_hz = 10.0;               ///< Frames per second, > 0.
  double range_noise_m = 0.03;         ///< Standard deviation of the range noise, m, >= 0.
  double dropout = 0.02;               ///< Probability that a ray returns nothing, [0, 1).
  void validate(const std::string& where) const;
};

/// Point-cloud perception: PCL voxel grid, known-map removal, Euclidean clusters, tracker.
struct PerceptionParams {
  double voxel_leaf_m = 0.5;           ///< VoxelGrid leaf size, m, > 0.
  double known_map_tolerance_m = 1.5;  ///< A point with map clearance below this is a building.
  /// EuclideanClusterExtraction distance, m, > 0. Above the default sensor's row spacing
  /// at 40 m (2.5 deg x 40 m = 1.7 m), so that grazing rows stay in their cluster.
  double cluster_tolerance_m = 2.5;
  int min_cluster_points = 3;  ///< Smaller clusters are noise, >= 1.
  /// More unknown points than this after the voxel grid (walls seen without a map) are
  /// downsampled again at twice the leaf, until at most this many remain (keeps clustering
  /// within a frame's time budget), >= 100.
  int max_cluster_input = 4000;
  double gate_m = 4.0;               ///< Association gate (after prediction), m, > 0.
  int max_missed_frames = 5;         ///< A track missed this many frames in view is dropped.
  double max_unseen_s = 4.0;         ///< A track unseen this long (in view or not) is dropped, s.
  double process_noise = 2.0;        ///< White-acceleration spectral density q, m^2/s^3.
  double measurement_noise_m = 0.5;  ///< Centroid measurement standard deviation, m.
  void validate(const std::string& where) const;
};

/// Pure pursuit, the reactive law and the switching laws.
struct ControllerParams {
  double lookahead_m = 20.0;               ///< Pure pursuit lookahead L, m (report table).
  double alpha_safe_rad = deg_to_rad(40);  ///< Safe angle alpha_safe, rad (40 deg, report table).
  double theta_rad = deg_to_rad(10);       ///< Theta: below it the sun decides, rad (10 deg).
  double trigger_distance_m = 25.0;        ///< Switching distance D (to the obstacle surface), m.
  double safety_distance_m = 5.0;          ///< Margin added to an obstacle's radius, m.
  double obstacle_speed_bound_mps = 8.0;   ///< V of Assumption 2: v_o_max < V < v_max, m/s.
  double heading_tolerance_rad =
      deg_to_rad(20);               ///< "Oriented towards p*" in switching law 2, rad.
  double replan_distance_m = 40.0;  ///< Replan when this far from the path, m (0: never).
  double replan_interval_s = 3.0;   ///< At most one replan per this many seconds.
  double goal_tolerance_m = 5.0;    ///< Goal reached within this horizontal distance, m.
  /// Known-building veto of an edge (hybrid): the edge's direction is sampled every this
  /// many metres out to trigger_distance_m against clearance < safety_distance_m, m, > 0.
  double building_veto_step_m = 2.0;
  /// Long-way turn (not in the report): the short turn towards the commanded heading is
  /// replaced by the long one when its predicted closest approach comes below this fraction
  /// of safety_distance_m (and the long one stays farther off), in [0, 1]. 1 (the full
  /// safety distance) made the vehicle loop round static spheres (Monte Carlo seed 86).
  double long_way_clearance_fraction = 0.2;
  /// Map guard (hybrid, not in the report): side probes this far off the heading, rad,
  /// 0 < near <= far <= pi. 0.785 and 1.571 rad (45 and 90 deg, rounded as the constants
  /// the guard was tuned with on Monte Carlo seeds 32, 86, 93).
  double guard_probe_near_rad = 0.785;
  double guard_probe_far_rad = 1.571;
  /// Map guard: the probes sample the building clearance every this many metres, m, > 0.
  double guard_probe_step_m = 1.0;
  void validate(const std::string& where) const;
};

/// The closed loop.
struct SimParams {
  double dt_s = 0.05;             ///< Control and integration step, s, > 0.
  double max_time_s = 0;          ///< Give up after this, s (<= 0: 4 x straight line + 60 s).
  std::uint64_t seed = 1;         ///< Sensor noise and dropouts.
  double solar_interval_s = 0.2;  ///< Sunlit / solar power evaluated this often, s.
  /// The recorded velocity error counts a track once it has been associated this many
  /// times (a confirmed track; younger ones have not settled), >= 1.
  int velocity_error_min_hits = 10;
  /// ... and matches it to the true obstacle whose centre lies within that obstacle's
  /// bounding radius plus this gate, m, >= 0.
  double velocity_error_gate_m = 1.0;
  void validate(const std::string& where) const;
};

}  // namespace helio::avoidance
