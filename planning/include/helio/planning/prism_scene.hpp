// A synthetic city of axis-aligned boxes ("prisms") with a fixed sun, for tests and for the
// report's synthetic scenes. Implements helio::shadow::Environment exactly: occupancy and
// clearance are closed-form, sunlit is an exact segment(or ray)-versus-box slab test.
#pragma once

#include "helio/planning/params.hpp"
#include "helio/planning/privacy.hpp"
#include "helio/shadow/environment.hpp"

#include <Eigen/Geometry>

#include <optional>
#include <string>
#include <vector>

namespace helio::planning {

/// The scene description.
struct PrismSceneConfig {
  Eigen::AlignedBox3d bounds{Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(100, 100, 100)};
  std::vector<Eigen::AlignedBox3d> prisms;  ///< Buildings, local metres.
  /// Sun as a point (the report's p(s) = (250, 800, 1800)): sunlit iff the segment from p to
  /// the sun point misses every prism. Otherwise sun_direction is used.
  std::optional<Eigen::Vector3d> sun_point;
  /// Unit vector towards the sun (used when sun_point is empty): sunlit iff the ray misses.
  Eigen::Vector3d sun_direction{0, 0, 1};
  /// Panel used by solar_power(): eta * P_sd * S * max(0, cos theta), the report's
  /// P_solar(theta) with the incidence of Klesh & Kabamba 2009.
  shadow::PanelParams panel;
};

/// Environment over a PrismSceneConfig. Ground is bounds.min().z; outside bounds is unknown
/// (below the ground occupied), so occupied() there.
class PrismScene final : public shadow::Environment {
 public:
  explicit PrismScene(PrismSceneConfig config);

  const PrismSceneConfig& config() const { return cfg_; }

  Eigen::AlignedBox3d bounds() const override { return cfg_.bounds; }
  /// Occupied inside a closed prism box or below the ground (under the bounds' footprint);
  /// unknown elsewhere outside bounds; free otherwise.
  shadow::Occupancy occupancy(const Eigen::Vector3d& p) const override;
  /// Euclidean distance to the nearest prism, the ground or a side/top face of the bounds.
  double clearance(const Eigen::Vector3d& p) const override;
  bool sunlit(const Eigen::Vector3d& p, shadow::UtcTime t) const override;
  double solar_power(const shadow::Pose& pose, shadow::UtcTime t) const override;
  /// Direction towards the sun seen from the origin (0, 0, 0) of the frame.
  shadow::SunPosition sun(shadow::UtcTime t) const override;

  /// Unit vector from p towards the sun.
  Eigen::Vector3d sun_direction_from(const Eigen::Vector3d& p) const;

 private:
  PrismSceneConfig cfg_;
};

/// A scenario file (assets/scenarios/*.json): scene, vehicle, lattice, mission, privacy.
struct Scenario {
  std::string name, description;
  PrismSceneConfig scene;
  VehicleParams vehicle;
  double resolution_m = 5, clearance_m = 0;
  Eigen::Vector3d start = Eigen::Vector3d::Zero(), goal = Eigen::Vector3d::Zero();
  double departure_unix_s = 0;
  std::optional<PrivacyModel> privacy;
};

/// Loads a prism-scene scenario file through the mission scenario reader
/// (load_mission_scenario, scenario.hpp). Throws helio::InputError (file, field, problem) or
/// RangeError; InputError also for a city scene or geographic mission points.
Scenario load_scenario(const std::string& path);

}  // namespace helio::planning
