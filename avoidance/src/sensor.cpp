// The simulated range sensor and the world ray casters.
#include "helio/avoidance/sensor.hpp"

#include "helio/mapping/errors.hpp"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include <cmath>
#include <limits>

namespace helio::avoidance {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Vector = Kernel::Vector_3;
using Ray = Kernel::Ray_3;
using Segment = Kernel::Segment_3;
using Triangle = Kernel::Triangle_3;
using TriangleIterator = std::vector<Triangle>::const_iterator;
using Primitive = CGAL::AABB_triangle_primitive<Kernel, TriangleIterator>;
using Traits = CGAL::AABB_traits<Kernel, Primitive>;
using Tree = CGAL::AABB_tree<Traits>;

/// Ray parameter where origin + s dir meets the plane z = ground_z, if in [0, max_s].
std::optional<double> ground_hit(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                                 double ground_z, double max_s) {
  if (!(d.z() < 0) || o.z() < ground_z) return std::nullopt;
  const double s = (ground_z - o.z()) / d.z();
  if (s > max_s) return std::nullopt;
  return s;
}

/// Moller-Trumbore ray / triangle parameter (the AABB tree found the triangle; this is
/// only its distance).
std::optional<double> ray_triangle(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                                   const Triangle& t) {
  auto v = [&](int i) {
    const Point& p = t.vertex(i);
    return Eigen::Vector3d(p.x(), p.y(), p.z());
  };
  const Eigen::Vector3d a = v(0), e1 = v(1) - a, e2 = v(2) - a;
  const Eigen::Vector3d pv = d.cross(e2);
  const double det = e1.dot(pv);
  if (std::abs(det) < 1e-14) return std::nullopt;
  const Eigen::Vector3d tv = o - a;
  const Eigen::Vector3d qv = tv.cross(e1);
  const double s = e2.dot(qv) / det;
  return s >= 0 ? std::optional<double>(s) : std::nullopt;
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

struct MeshCaster::Impl {
  std::vector<Triangle> triangles;
  Tree tree;
};

MeshCaster::MeshCaster(const mapping::CityMesh& mesh, double ground_z)
    : impl_(std::make_unique<Impl>()), ground_z_(ground_z) {
  impl_->triangles.reserve(mesh.triangles.size());
  for (const auto& tri : mesh.triangles) {
    if (tri[0] >= mesh.vertices.size() || tri[1] >= mesh.vertices.size() ||
        tri[2] >= mesh.vertices.size())
      throw RangeError("MeshCaster: triangle vertex index out of range");
    const auto& a = mesh.vertices[tri[0]];
    const auto& b = mesh.vertices[tri[1]];
    const auto& c = mesh.vertices[tri[2]];
    Point pa(a.x(), a.y(), a.z()), pb(b.x(), b.y(), b.z()), pc(c.x(), c.y(), c.z());
    if (CGAL::collinear(pa, pb, pc)) continue;
    impl_->triangles.emplace_back(pa, pb, pc);
  }
  impl_->tree.insert(impl_->triangles.cbegin(), impl_->triangles.cend());
  impl_->tree.build();
  if (!impl_->triangles.empty()) impl_->tree.accelerate_distance_queries();
}

MeshCaster::~MeshCaster() = default;

std::optional<double> MeshCaster::cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                                       double max_s) const {
  std::optional<double> best = ground_hit(o, d, ground_z_, max_s);
  if (impl_->triangles.empty()) return best;
  const double reach = best ? *best : max_s;
  const Eigen::Vector3d e = o + reach * d;
  // The segment test prunes the tree to the sensor's reach; most rays in open air stop here.
  const Segment seg(Point(o.x(), o.y(), o.z()), Point(e.x(), e.y(), e.z()));
  if (!impl_->tree.do_intersect(seg)) return best;
  const auto id =
      impl_->tree.first_intersected_primitive(Ray(seg.source(), Vector(d.x(), d.y(), d.z())));
  if (!id) return best;
  const auto s = ray_triangle(o, d, **id);
  if (s && *s <= reach) return s;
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
    const double el = p_.v_rays == 1 ? 0.0 : -p_.v_fov_rad / 2 + (j + 0.5) * p_.v_fov_rad / p_.v_rays;
    for (int i = 0; i < p_.h_rays; ++i) {
      const double az =
          heading + (p_.h_rays == 1 ? 0.0 : -p_.h_fov_rad / 2 + (i + 0.5) * p_.h_fov_rad / p_.h_rays);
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
