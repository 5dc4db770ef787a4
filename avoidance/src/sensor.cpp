// The simulated range sensor and the world ray casters.
#include "helio/avoidance/sensor.hpp"

#include "helio/mapping/errors.hpp"

#include <cmath>
#include <limits>

namespace helio::avoidance {
namespace {

/// Ray parameter where origin + s dir meets the plane z = ground_z, if in [0, max_s].
std::optional<double> ground_hit(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                                 double ground_z, double max_s) {
  if (!(d.z() < 0) || o.z() < ground_z) return std::nullopt;
  const double s = (ground_z - o.z()) / d.z();
  if (s > max_s) return std::nullopt;
  return s;
}

}  // namespace

BoxCaster::BoxCaster(std::vector<Eigen::AlignedBox3d> boxes, double ground_z)
    : boxes_(std::move(boxes)), ground_z_(ground_z) {}

std::optional<double> BoxCaster::cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                                      double max_s) const {
  std::optional<double> best = ground_hit(o, d, ground_z_, max_s);
  for (const auto& b : boxes_) {
    const auto s = ray_box(o, d, b, best ? *best : max_s);
    if (s && (!best || *s < *best)) best = s;
  }
  return best;
}

MeshCaster::MeshCaster(const mapping::CityMesh& mesh, double ground_z)
    : mesh_(mesh), ground_z_(ground_z) {}

std::optional<double> MeshCaster::cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                                       double max_s) const {
  std::optional<double> best = ground_hit(o, d, ground_z_, max_s);
  const double reach = best ? *best : max_s;
  if (!(reach > 0)) return best;  // on the ground plane already
  const auto hit = mesh_.first_hit(o, d, reach);
  if (hit) return hit->distance_m;
  return best;
}

RangeSensor::RangeSensor(SensorParams params, std::shared_ptr<const WorldCaster> world,
                         std::uint64_t seed)
    : p_(params), world_(std::move(world)), rng_(seed) {
  p_.validate("sensor");
}

std::vector<Eigen::Vector3d> RangeSensor::directions(double heading) const {
  std::vector<Eigen::Vector3d> out;
  out.reserve(std::size_t(p_.h_rays) * std::size_t(p_.v_rays));
  for (int j = 0; j < p_.v_rays; ++j) {
    const double el =
        p_.v_rays == 1 ? 0.0 : -p_.v_fov_rad / 2 + (j + 0.5) * p_.v_fov_rad / p_.v_rays;
    for (int i = 0; i < p_.h_rays; ++i) {
      const double az =
          heading +
          (p_.h_rays == 1 ? 0.0 : -p_.h_fov_rad / 2 + (i + 0.5) * p_.h_fov_rad / p_.h_rays);
      out.emplace_back(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    }
  }
  return out;
}

SensorFrame RangeSensor::scan(const Eigen::Vector3d& origin, double heading,
                              const std::vector<DynamicObstacle>& obstacles, double t) {
  SensorFrame f;
  std::normal_distribution<double> noise(0.0, p_.range_noise_m);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  // Obstacles whose bounding sphere is out of reach are skipped for every ray.
  std::vector<const DynamicObstacle*> near;
  for (const auto& o : obstacles)
    if ((o.centre(t) - origin).norm() - o.bounding_radius() <= p_.range_m) near.push_back(&o);
  const auto dirs = directions(heading);
  f.rays = dirs.size();
  f.cloud.reserve(dirs.size());
  for (const auto& d : dirs) {
    // Draw both numbers for every ray so that a frame's noise does not depend on the hits.
    const bool dropped = uni(rng_) < p_.dropout;
    const double n = p_.range_noise_m > 0 ? noise(rng_) : 0.0;
    // Plain doubles (infinity = no return) keep GCC's -Wmaybe-uninitialized quiet.
    double hit = std::numeric_limits<double>::infinity();
    if (world_)
      if (const auto sw = world_->cast(origin, d, p_.range_m)) hit = *sw;
    bool obstacle = false;
    for (const auto* o : near) {
      const auto so = o->ray_hit(origin, d, std::min(hit, p_.range_m), t);
      if (so && *so < hit) {
        hit = *so;
        obstacle = true;
      }
    }
    if (!std::isfinite(hit) || dropped) continue;
    const double r = std::max(0.0, hit + n);
    const Eigen::Vector3d q = origin + r * d;
    f.cloud.push_back(pcl::PointXYZ(float(q.x()), float(q.y()), float(q.z())));
    if (obstacle) ++f.obstacle_hits;
  }
  f.cloud.width = std::uint32_t(f.cloud.size());
  f.cloud.height = 1;
  return f;
}

}  // namespace helio::avoidance
