#include "helio/planning/prism_scene.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/planning/scenario.hpp"

#include <cmath>
#include <limits>

namespace helio::planning {
namespace {

/// Slab test: does p + s * d for s in (s_lo, s_hi] meet the closed box?
bool segment_hits_box(const Eigen::Vector3d& p, const Eigen::Vector3d& d, double s_lo, double s_hi,
                      const Eigen::AlignedBox3d& b) {
  double lo = s_lo, hi = s_hi;
  for (int a = 0; a < 3; ++a) {
    if (d[a] == 0) {
      if (p[a] < b.min()[a] || p[a] > b.max()[a]) return false;
      continue;
    }
    double t1 = (b.min()[a] - p[a]) / d[a], t2 = (b.max()[a] - p[a]) / d[a];
    if (t1 > t2) std::swap(t1, t2);
    lo = std::max(lo, t1);
    hi = std::min(hi, t2);
    if (lo > hi) return false;
  }
  return true;
}

}  // namespace

PrismScene::PrismScene(PrismSceneConfig config) : cfg_(std::move(config)) {
  if (!cfg_.sun_point && !(cfg_.sun_direction.norm() > 0))
    throw RangeError("prism scene: sun_direction must be non-zero");
  if (!cfg_.sun_point) cfg_.sun_direction.normalize();
}

shadow::Occupancy PrismScene::occupancy(const Eigen::Vector3d& p) const {
  const Eigen::AlignedBox3d& b = cfg_.bounds;
  if (!b.contains(p)) {
    const bool below_ground = p.z() < b.min().z() && p.x() >= b.min().x() && p.x() <= b.max().x() &&
                              p.y() >= b.min().y() && p.y() <= b.max().y();
    return below_ground ? shadow::Occupancy::occupied : shadow::Occupancy::unknown;
  }
  for (const auto& q : cfg_.prisms)
    if (q.contains(p)) return shadow::Occupancy::occupied;
  return shadow::Occupancy::free;
}

double PrismScene::clearance(const Eigen::Vector3d& p) const {
  if (occupied(p)) return 0.0;
  const auto& B = cfg_.bounds;
  double d = std::min({p.x() - B.min().x(), B.max().x() - p.x(), p.y() - B.min().y(),
                       B.max().y() - p.y(), p.z() - B.min().z(), B.max().z() - p.z()});
  for (const auto& b : cfg_.prisms) d = std::min(d, std::sqrt(b.squaredExteriorDistance(p)));
  return d;
}

Eigen::Vector3d PrismScene::sun_direction_from(const Eigen::Vector3d& p) const {
  if (cfg_.sun_point) return (*cfg_.sun_point - p).normalized();
  return cfg_.sun_direction;
}

bool PrismScene::sunlit(const Eigen::Vector3d& p, shadow::UtcTime) const {
  for (const auto& b : cfg_.prisms)
    if (b.contains(p)) return false;
  Eigen::Vector3d d;
  double s_hi;
  if (cfg_.sun_point) {
    d = *cfg_.sun_point - p;  // the segment p -> sun, s in (0, 1]
    s_hi = 1.0;
  } else {
    d = cfg_.sun_direction;
    s_hi = std::numeric_limits<double>::infinity();
  }
  if (!(d.z() > 0)) return false;  // sun at or below the horizon
  for (const auto& b : cfg_.prisms)
    if (segment_hits_box(p, d, 0.0, s_hi, b)) return false;
  return true;
}

double PrismScene::solar_power(const shadow::Pose& pose, shadow::UtcTime t) const {
  if (!sunlit(pose.position, t)) return 0.0;
  const Eigen::Vector3d s = sun_direction_from(pose.position);
  const double e = std::asin(std::clamp(s.z(), -1.0, 1.0));  // elevation
  const double a = std::atan2(s.x(), s.y());                 // azimuth from north
  // Klesh & Kabamba (2009): cos(theta) = cos(phi) sin(e) - cos(e) sin(a - psi) sin(phi).
  const double cos_theta = std::cos(pose.bank_rad) * std::sin(e) -
                           std::cos(e) * std::sin(a - pose.heading_rad) * std::sin(pose.bank_rad);
  if (cos_theta <= 0) return 0.0;
  return cfg_.panel.peak_power_w() * cos_theta;
}

shadow::SunPosition PrismScene::sun(shadow::UtcTime) const {
  shadow::SunPosition s;
  const Eigen::Vector3d d = sun_direction_from(Eigen::Vector3d::Zero());
  s.direction_enu = d;
  s.azimuth_rad = std::atan2(d.x(), d.y());
  s.zenith_rad = std::acos(std::clamp(d.z(), -1.0, 1.0));
  s.apparent_zenith_rad = s.zenith_rad;
  return s;
}

Scenario load_scenario(const std::string& path) {
  // One reader: the scenario file is a mission scenario that must be a prism scene.
  const MissionScenario m = load_mission_scenario(path);
  if (!m.prisms) throw InputError(path + ": a prism scene ('bounds') is needed here, not 'city'");
  if (!m.start.local || !m.goal.local)
    throw InputError(path + ": mission.start and mission.goal must be local [x, y, z] here");
  Scenario s;
  s.name = m.name;
  s.description = m.description;
  s.scene = *m.prisms;
  s.vehicle = m.request.vehicle;
  s.resolution_m = m.request.resolution_m;
  s.clearance_m = m.request.clearance_m;
  s.start = *m.start.local;
  s.goal = *m.goal.local;
  s.departure_unix_s = m.request.departure.unix_s;
  s.privacy = m.request.privacy;
  return s;
}

}  // namespace helio::planning
