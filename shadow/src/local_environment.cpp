#include "helio/shadow/local_environment.hpp"

#include "helio/mapping/clearance.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/shadow/exact_shadow.hpp"

#include <cmath>
#include <string>

namespace helio::shadow {

LocalEnvironment::LocalEnvironment(std::shared_ptr<const mapping::CityBundle> bundle,
                                   LocalEnvironmentOptions options, std::optional<Atlas> atlas)
    : bundle_(std::move(bundle)), opt_(std::move(options)), atlas_(std::move(atlas)) {
  if (!bundle_ || !bundle_->occupancy)
    throw InputError("local environment: the city bundle has no occupancy map");
  if (!(opt_.max_clearance_m > 0) || !std::isfinite(opt_.max_clearance_m))
    throw RangeError("local environment: max_clearance_m must be > 0, got " +
                     std::to_string(opt_.max_clearance_m));
  if (!(opt_.sun_window_s > 0) || !(opt_.sun_cache_step_s > 0))
    throw RangeError("local environment: sun_window_s and sun_cache_step_s must be > 0");
  if (opt_.fixed_sun_enu) {
    if (!opt_.fixed_sun_enu->allFinite() || !(opt_.fixed_sun_enu->norm() > 0))
      throw RangeError("local environment: fixed sun direction must be finite and non-zero");
    opt_.fixed_sun_enu->normalize();
  }
  opt_.solar.validate();
  if (atlas_ && !bundle_->metadata.bundle_id.empty() &&
      atlas_->bundle_id() != bundle_->metadata.bundle_id)
    throw InputError("local environment: atlas was built for bundle '" + atlas_->bundle_id() +
                     "', not for '" + bundle_->metadata.bundle_id + "'");
  if (opt_.sun_window_start && !opt_.fixed_sun_enu) {
    const auto& o = bundle_->metadata.origin;
    const auto count =
        static_cast<std::size_t>(std::ceil(opt_.sun_window_s / opt_.sun_cache_step_s)) + 1;
    sun_cache_.emplace(o.lat_deg, o.lon_deg, o.h_m, *opt_.sun_window_start, opt_.sun_cache_step_s,
                       std::max<std::size_t>(count, 2), opt_.atmosphere);
  }
}

LocalEnvironment::~LocalEnvironment() = default;

Eigen::AlignedBox3d LocalEnvironment::bounds() const { return bundle_->occupancy->bounds(); }

Occupancy LocalEnvironment::occupancy(const Eigen::Vector3d& p) const {
  switch (bundle_->occupancy->state(p)) {
    case mapping::CellState::kFree:
      return Occupancy::free;
    case mapping::CellState::kOccupied:
      return Occupancy::occupied;
    case mapping::CellState::kUnknown:
      return Occupancy::unknown;
  }
  return Occupancy::unknown;
}

const mapping::ClearanceMap& LocalEnvironment::clearance_map() const {
  std::call_once(clearance_once_, [this] {
    const auto box = opt_.clearance_box ? opt_.clearance_box->intersection(bounds()) : bounds();
    clearance_ = std::make_unique<mapping::ClearanceMap>(bundle_->occupancy->shared_tree(), box,
                                                         opt_.max_clearance_m);
    clearance_built_.store(true, std::memory_order_release);
  });
  return *clearance_;
}

double LocalEnvironment::clearance(const Eigen::Vector3d& p) const {
  if (occupied(p)) return 0.0;
  const double d = clearance_map().distance(p);
  return d < 0 ? 0.0 : d;  // outside the clearance box: unknown, so no clearance
}

const ExactShadow& LocalEnvironment::exact_shadow() const {
  std::call_once(exact_once_, [this] { exact_ = std::make_unique<ExactShadow>(bundle_->mesh); });
  return *exact_;
}

SunPosition LocalEnvironment::sun(UtcTime t) const {
  if (opt_.fixed_sun_enu) {
    SunPosition s;
    const Eigen::Vector3d& d = *opt_.fixed_sun_enu;
    s.direction_enu = d;
    s.azimuth_rad = std::atan2(d.x(), d.y());
    s.zenith_rad = std::acos(std::clamp(d.z(), -1.0, 1.0));
    s.apparent_zenith_rad = s.zenith_rad;
    return s;
  }
  if (sun_cache_ && sun_cache_->contains(t)) return sun_cache_->at_unchecked(t);
  const auto& o = bundle_->metadata.origin;
  return sun_position(o.lat_deg, o.lon_deg, o.h_m, t, opt_.atmosphere);
}

bool LocalEnvironment::sunlit(const Eigen::Vector3d& p, UtcTime t) const {
  // A fixed sun has no atlas slot: the atlas was built for the ephemeris.
  if (atlas_ && opt_.shadow_mode == ShadowMode::atlas && !opt_.fixed_sun_enu) {
    const Light l = atlas_->lookup(p, t);
    if (l != Light::kUnknown) return l == Light::kSunlit;
  }
  const SunPosition s = sun(t);
  if (!s.above_horizon()) return false;
  return exact_shadow().sunlit(p, s.direction_enu);
}

std::vector<bool> LocalEnvironment::sunlit_batch(const std::vector<Eigen::Vector3d>& points,
                                                 UtcTime t) const {
  std::vector<bool> out(points.size(), false);
  const SunPosition s = sun(t);
  if (!s.above_horizon()) return out;
  std::vector<Eigen::Vector3d> rest;
  std::vector<std::size_t> rest_index;
  // The slot is found once for the batch (Atlas::lookup(p, t) would search it per point, and
  // evaluate the ephemeris per point when t is near no slot). Without a slot the atlas has no
  // answer for a sun above the horizon, so every point goes to the exact test.
  std::optional<std::size_t> slot;
  if (atlas_ && opt_.shadow_mode == ShadowMode::atlas && !opt_.fixed_sun_enu)
    slot = atlas_->slot_for(t);
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (slot) {
      const Light l = atlas_->lookup(points[i], *slot);
      if (l != Light::kUnknown) {
        out[i] = l == Light::kSunlit;
        continue;
      }
    }
    rest.push_back(points[i]);
    rest_index.push_back(i);
  }
  if (!rest.empty()) {
    const auto shaded = exact_shadow().shaded_batch(rest, s.direction_enu);
    for (std::size_t i = 0; i < rest.size(); ++i) out[rest_index[i]] = shaded[i] == 0;
  }
  return out;
}

double LocalEnvironment::solar_power(const Pose& pose, UtcTime t) const {
  const SunPosition s = sun(t);
  if (!s.above_horizon()) return 0.0;
  const bool lit = sunlit(pose.position, t);
  if (!lit) return 0.0;
  const double altitude_m = bundle_->metadata.origin.h_m + pose.position.z();
  return shadow::solar_power(opt_.solar, pose, s, lit, altitude_m);
}

std::vector<double> LocalEnvironment::solar_power_batch(const std::vector<Pose>& poses,
                                                        UtcTime t) const {
  std::vector<double> out(poses.size(), 0.0);
  const SunPosition s = sun(t);
  if (!s.above_horizon()) return out;
  std::vector<Eigen::Vector3d> points;
  points.reserve(poses.size());
  for (const auto& pose : poses) points.push_back(pose.position);
  const std::vector<bool> lit = sunlit_batch(points, t);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    if (!lit[i]) continue;
    const double altitude_m = bundle_->metadata.origin.h_m + poses[i].position.z();
    out[i] = shadow::solar_power(opt_.solar, poses[i], s, true, altitude_m);
  }
  return out;
}

}  // namespace helio::shadow
