#include "helio/planning/prism_scene.hpp"

#include "json_fields.hpp"

#include "helio/mapping/errors.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

namespace helio::planning {
namespace {

/// Slab test: does p + s * d for s in (s_lo, s_hi] meet the closed box?
bool segment_hits_box(const Eigen::Vector3d& p, const Eigen::Vector3d& d, double s_lo,
                      double s_hi, const Eigen::AlignedBox3d& b) {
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
  const double a = std::atan2(s.x(), s.y());                   // azimuth from north
  // Klesh & Kabamba (2009): cos(theta) = cos(phi) sin(e) - cos(e) sin(a - psi) sin(phi).
  const double cos_theta = std::cos(pose.bank_rad) * std::sin(e) -
                           std::cos(e) * std::sin(a - pose.heading_rad) * std::sin(pose.bank_rad);
  if (cos_theta <= 0) return 0.0;
  return cfg_.panel_efficiency * cfg_.solar_density_w_m2 * cfg_.panel_area_m2 * cos_theta;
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

// ---------------------------------------------------------------------------------------------

namespace {

using nlohmann::json;
using json_fields::box;
using json_fields::number;
using json_fields::vec3;




}  // namespace

Scenario parse_scenario(const std::string& text, const std::string& where) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    throw InputError(where + ": malformed JSON: " + e.what());
  }
  if (!j.is_object()) throw InputError(where + ": expected a JSON object");
  Scenario s;
  s.name = j.value("name", "");
  s.description = j.value("description", "");
  if (!j.contains("bounds")) throw InputError(where + ": missing field 'bounds'");
  s.scene.bounds = box(j["bounds"], where, "bounds");
  if (j.contains("prisms")) {
    if (!j["prisms"].is_array()) throw InputError(where + ": field 'prisms' must be an array");
    for (std::size_t i = 0; i < j["prisms"].size(); ++i)
      s.scene.prisms.push_back(box(j["prisms"][i], where, "prisms[" + std::to_string(i) + "]"));
  }
  if (!j.contains("sun")) throw InputError(where + ": missing field 'sun'");
  const auto& sun = j["sun"];
  if (sun.contains("point")) s.scene.sun_point = vec3(sun["point"], where, "sun.point");
  else if (sun.contains("direction")) {
    s.scene.sun_direction = vec3(sun["direction"], where, "sun.direction");
    if (!(s.scene.sun_direction.norm() > 0))
      throw RangeError(where + ": field 'sun.direction' must be non-zero");
  } else
    throw InputError(where + ": field 'sun' needs 'point' or 'direction'");
  if (j.contains("vehicle")) s.vehicle = vehicle_params_from_json(j["vehicle"].dump(), where + " (vehicle)");
  s.scene.panel_efficiency = s.vehicle.panel_efficiency;
  s.scene.panel_area_m2 = s.vehicle.panel_area_m2;
  s.scene.solar_density_w_m2 = s.vehicle.solar_density_w_m2;
  if (j.contains("planning")) {
    const auto& p = j["planning"];
    if (p.contains("resolution_m")) s.resolution_m = number(p["resolution_m"], where, "planning.resolution_m");
    if (p.contains("clearance_m")) s.clearance_m = number(p["clearance_m"], where, "planning.clearance_m");
    if (!(s.resolution_m > 0)) throw RangeError(where + ": field 'planning.resolution_m' must be > 0");
    if (s.clearance_m < 0) throw RangeError(where + ": field 'planning.clearance_m' must be >= 0");
  }
  if (!j.contains("mission")) throw InputError(where + ": missing field 'mission'");
  const auto& m = j["mission"];
  if (!m.contains("start") || !m.contains("goal"))
    throw InputError(where + ": field 'mission' needs 'start' and 'goal'");
  s.start = vec3(m["start"], where, "mission.start");
  s.goal = vec3(m["goal"], where, "mission.goal");
  if (m.contains("departure_unix_s"))
    s.departure_unix_s = number(m["departure_unix_s"], where, "mission.departure_unix_s");
  if (j.contains("privacy")) s.privacy = json_fields::privacy(j["privacy"], where);
  return s;
}

Scenario load_scenario(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot open file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_scenario(ss.str(), path);
}

}  // namespace helio::planning
