// The in-process Environment: a city bundle (occupancy, clearance, mesh), an optional shadow
// atlas, the sun from ERFA through a SunCache, and the solar power model of solar.hpp.
#pragma once

#include "helio/mapping/bundle.hpp"
#include "helio/shadow/atlas.hpp"
#include "helio/shadow/environment.hpp"
#include "helio/shadow/shadow_mode.hpp"
#include "helio/shadow/solar.hpp"
#include "helio/shadow/sun.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <atomic>
#include <memory>
#include <mutex>
#include <optional>

namespace helio::mapping {
class ClearanceMap;
}

namespace helio::shadow {

class ExactShadow;

/// Options of a LocalEnvironment. Defaults in one place; validated by the constructor.
struct LocalEnvironmentOptions {
  /// Box over which the clearance map is computed (local metres); default: the occupancy
  /// map's bounds. Outside it clearance() answers 0 (unknown counts as no clearance).
  std::optional<Eigen::AlignedBox3d> clearance_box;
  double max_clearance_m = 20.0;  ///< Cap of clearance(), metres, > 0.
  ShadowMode shadow_mode = ShadowMode::atlas;
  SolarParams solar;      ///< Panel and irradiance model for solar_power().
  Atmosphere atmosphere;  ///< Refraction of the sun position.
  /// Sun cache window [sun_window_start, + sun_window_s]; without a start every sun(t)
  /// runs the full ERFA chain. Outside the window sun(t) runs ERFA too.
  std::optional<UtcTime> sun_window_start;
  double sun_window_s = 6 * 3600.0;  ///< Seconds, > 0.
  double sun_cache_step_s = 60.0;    ///< Seconds, > 0 (60 s: error far below 1e-4 degrees).
  /// A fixed sun (unit vector towards the sun, local ENU) replaces the ephemeris for every t.
  std::optional<Eigen::Vector3d> fixed_sun_enu;
};

/// Environment over a CityBundle. The exact shadow tree and the clearance map are built on
/// first use (thread-safe); all queries are const and may be called from many threads.
class LocalEnvironment final : public Environment {
 public:
  /// Throws RangeError for invalid options, InputError when the atlas belongs to another
  /// bundle (bundle ids differ) or the bundle has no occupancy map.
  LocalEnvironment(std::shared_ptr<const mapping::CityBundle> bundle,
                   LocalEnvironmentOptions options = {}, std::optional<Atlas> atlas = {});
  ~LocalEnvironment() override;
  LocalEnvironment(const LocalEnvironment&) = delete;
  LocalEnvironment& operator=(const LocalEnvironment&) = delete;

  /// The occupancy map's mapped volume, local ENU metres.
  Eigen::AlignedBox3d bounds() const override;
  /// OccupancyMap::state, the OctoMap tree's node at p: occupied or free; no node, or p
  /// outside the mapped volume: unknown.
  Occupancy occupancy(const Eigen::Vector3d& p) const override;
  /// ClearanceMap distance over the clearance box (capped); 0 outside the box.
  double clearance(const Eigen::Vector3d& p) const override;
  /// True once the clearance map is built (by the first clearance() call); until then a
  /// clearance() may take seconds (a server asks this through CityServices::clearance_ready).
  bool clearance_ready() const { return clearance_built_.load(std::memory_order_acquire); }
  /// Atlas answer (ShadowMode::atlas) or ExactShadow at sun(t).direction_enu.
  bool sunlit(const Eigen::Vector3d& p, UtcTime t) const override;
  /// One atlas slot search and one sun position for the batch; the rest in one exact batch.
  std::vector<bool> sunlit_batch(const std::vector<Eigen::Vector3d>& points,
                                 UtcTime t) const override;
  /// shadow::solar_power(options.solar, pose, sun(t), sunlit(p, t), origin height + z), W;
  /// 0 when the sun is below the horizon or p is shaded.
  double solar_power(const Pose& pose, UtcTime t) const override;
  /// One sun position and one sunlit_batch for all poses.
  std::vector<double> solar_power_batch(const std::vector<Pose>& poses, UtcTime t) const override;
  /// Sun at the bundle origin: fixed sun, SunCache inside its window, else ERFA.
  SunPosition sun(UtcTime t) const override;

  const mapping::CityBundle& bundle() const { return *bundle_; }
  const LocalEnvironmentOptions& options() const { return opt_; }
  bool has_atlas() const { return atlas_.has_value(); }
  /// The exact shadow tree over the bundle mesh (built on first call).
  const ExactShadow& exact_shadow() const;

 private:
  const mapping::ClearanceMap& clearance_map() const;

  std::shared_ptr<const mapping::CityBundle> bundle_;
  LocalEnvironmentOptions opt_;
  std::optional<Atlas> atlas_;
  std::optional<SunCache> sun_cache_;
  mutable std::once_flag exact_once_, clearance_once_;
  mutable std::atomic<bool> clearance_built_{false};
  mutable std::unique_ptr<ExactShadow> exact_;
  mutable std::unique_ptr<mapping::ClearanceMap> clearance_;
};

}  // namespace helio::shadow
