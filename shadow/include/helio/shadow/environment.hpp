// The environment interface: what planning and avoidance see of the city.
//
// Implementations: LocalEnvironment (in-process over a city bundle and its shadow atlas),
// server::RemoteEnvironment (the socket client, docs/protocol.md), app::VoxelGridEnvironment
// (MovingAI maps) and the test environments. tests/app/test_environment_conformance.cpp runs
// one conformance test against the first three: same answers local and remote.
#pragma once

#include "helio/shadow/time.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <vector>

namespace helio::shadow {

/// Where the sun is, seen from a place at a time.
struct SunPosition {
  double azimuth_rad = 0;                  ///< From true north, eastward.
  double zenith_rad = 0;                   ///< Geometric (no refraction).
  double apparent_zenith_rad = 0;          ///< With atmospheric refraction.
  Eigen::Vector3d direction_enu{0, 0, 1};  ///< Unit vector towards the (apparent) sun, local ENU.
  bool above_horizon() const { return direction_enu.z() > 0; }
};

/// Attitude of the vehicle for panel incidence: heading from true north eastward, bank
/// (roll, right wing down positive) and pitch (nose up positive), radians.
struct Pose {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< Local ENU metres.
  double heading_rad = 0;
  double bank_rad = 0;
  double pitch_rad = 0;
};

/// What the map knows about a point (OctoMap's three node states).
enum class Occupancy {
  free,      ///< Mapped and empty: air.
  occupied,  ///< Mapped and solid: a building, the ground or below it.
  unknown,   ///< Not mapped: outside the mapped volume, or a cell the map never observed.
};

/// "free", "occupied" or "unknown" (the protocol's words, docs/protocol.md).
const char* to_string(Occupancy o);

/// The city as planners and avoidance see it. Single queries are pure virtual; every batch
/// form defaults to a loop over its single query and returns one answer per input, in order,
/// equal to that single query's answer (implementations override where they do better; the
/// conformance test tests/app/test_environment_conformance.cpp checks the equality).
/// All queries are const and may be called from several threads at once.
class Environment {
 public:
  virtual ~Environment() = default;

  /// The mapped volume, local ENU metres. Outside it occupancy() is unknown.
  virtual Eigen::AlignedBox3d bounds() const = 0;
  /// Free, occupied or unknown at p (outside bounds(): unknown).
  virtual Occupancy occupancy(const Eigen::Vector3d& p) const = 0;
  /// Not known to be free: occupied or unknown. A vehicle may only be where the map says
  /// free, so planners treat unknown space as an obstacle; this is the only definition.
  bool occupied(const Eigen::Vector3d& p) const { return occupancy(p) != Occupancy::free; }
  /// Distance to the nearest obstacle, metres, capped at the implementation's maximum; 0
  /// wherever occupied(p) (so unknown space has no clearance either).
  virtual double clearance(const Eigen::Vector3d& p) const = 0;
  /// Direct sun reaches p at time t (false when the sun is below the horizon).
  virtual bool sunlit(const Eigen::Vector3d& p, UtcTime t) const = 0;
  /// Electrical power of the panels for a pose at time t, watts (0 in shadow).
  virtual double solar_power(const Pose& pose, UtcTime t) const = 0;
  /// Sun position at the bundle's origin at time t.
  virtual SunPosition sun(UtcTime t) const = 0;

  // Batch forms: out[i] equals the single query at points[i] (poses[i], times[i]).
  virtual std::vector<Occupancy> occupancy_batch(const std::vector<Eigen::Vector3d>& points) const;
  /// From occupancy_batch, as occupied() is from occupancy().
  std::vector<bool> occupied_batch(const std::vector<Eigen::Vector3d>& points) const;
  virtual std::vector<double> clearance_batch(const std::vector<Eigen::Vector3d>& points) const;
  virtual std::vector<bool> sunlit_batch(const std::vector<Eigen::Vector3d>& points,
                                         UtcTime t) const;
  virtual std::vector<double> solar_power_batch(const std::vector<Pose>& poses, UtcTime t) const;
  virtual std::vector<SunPosition> sun_batch(const std::vector<UtcTime>& times) const;
};

}  // namespace helio::shadow
