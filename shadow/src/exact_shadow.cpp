// Exact shadow test: CGAL AABB tree of the city's triangles, ray towards the sun.
#include "helio/shadow/exact_shadow.hpp"

#include "helio/mapping/errors.hpp"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <string>

namespace helio::shadow {

namespace {
// Epick: exact predicates (do_intersect is decided exactly on the double inputs).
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
}  // namespace

struct ExactShadow::Impl {
  std::vector<Triangle> triangles;
  std::vector<std::uint32_t> building;  // per kept triangle
  Tree tree;
  Eigen::AlignedBox3d box;

  Ray shadow_ray(const Eigen::Vector3d& p, const Eigen::Vector3d& s) const {
    const Eigen::Vector3d start = p + kShadowRayOffsetM * s;
    return Ray(Point(start.x(), start.y(), start.z()), Vector(s.x(), s.y(), s.z()));
  }
};

ExactShadow::ExactShadow(const mapping::CityMesh& mesh) : impl_(std::make_unique<Impl>()) {
  const auto n_vertices = mesh.vertices.size();
  for (const auto& v : mesh.vertices) {
    if (!v.allFinite()) throw RangeError("ExactShadow: mesh has a non-finite vertex");
  }
  impl_->triangles.reserve(mesh.triangles.size());
  impl_->building.reserve(mesh.triangles.size());
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tri = mesh.triangles[t];
    for (auto idx : tri) {
      if (idx >= n_vertices) {
        throw RangeError("ExactShadow: triangle " + std::to_string(t) + " has vertex index " +
                         std::to_string(idx) + " >= vertex count " + std::to_string(n_vertices));
      }
    }
    const auto& a = mesh.vertices[tri[0]];
    const auto& b = mesh.vertices[tri[1]];
    const auto& c = mesh.vertices[tri[2]];
    Point pa(a.x(), a.y(), a.z()), pb(b.x(), b.y(), b.z()), pc(c.x(), c.y(), c.z());
    if (CGAL::collinear(pa, pb, pc)) continue;  // no area: cannot block a ray (measure zero)
    impl_->triangles.emplace_back(pa, pb, pc);
    impl_->building.push_back(t < mesh.triangle_building.size() ? mesh.triangle_building[t] : 0);
    impl_->box.extend(a);
    impl_->box.extend(b);
    impl_->box.extend(c);
  }
  impl_->tree.insert(impl_->triangles.cbegin(), impl_->triangles.cend());
  impl_->tree.build();  // built now, so later const queries never build lazily
}

ExactShadow::~ExactShadow() = default;
ExactShadow::ExactShadow(ExactShadow&&) noexcept = default;
ExactShadow& ExactShadow::operator=(ExactShadow&&) noexcept = default;

bool ExactShadow::shaded(const Eigen::Vector3d& p, const Eigen::Vector3d& sun_enu) const {
  if (!(sun_enu.z() > 0)) return true;  // night, or the sun exactly on the horizon
  if (impl_->triangles.empty()) return false;
  return impl_->tree.do_intersect(impl_->shadow_ray(p, sun_enu));
}

std::optional<std::uint32_t> ExactShadow::first_blocker(const Eigen::Vector3d& p,
                                                        const Eigen::Vector3d& sun_enu) const {
  if (!(sun_enu.z() > 0) || impl_->triangles.empty()) return std::nullopt;
  const auto hit = impl_->tree.first_intersected_primitive(impl_->shadow_ray(p, sun_enu));
  if (!hit) return std::nullopt;
  const auto index = static_cast<std::size_t>(*hit - impl_->triangles.cbegin());
  return impl_->building[index];
}

std::optional<RayHit> ExactShadow::first_hit(const Eigen::Vector3d& origin,
                                             const Eigen::Vector3d& direction,
                                             double max_distance_m) const {
  if (!origin.allFinite()) throw RangeError("raycast: origin must be finite");
  const double n = direction.norm();
  if (!direction.allFinite() || !(n > 0))
    throw RangeError("raycast: direction must be finite and non-zero");
  if (!(max_distance_m > 0)) throw RangeError("raycast: max_distance_m must be > 0");
  if (impl_->triangles.empty()) return std::nullopt;
  const Eigen::Vector3d d = direction / n;
  const Point o(origin.x(), origin.y(), origin.z());
  if (std::isfinite(max_distance_m)) {
    // A bounded ray (a sensor's reach) is tested as a segment first: most rays in open air
    // stop at this cheap, exact predicate.
    const Eigen::Vector3d e = origin + max_distance_m * d;
    if (!impl_->tree.do_intersect(Segment(o, Point(e.x(), e.y(), e.z())))) return std::nullopt;
  }
  const auto hit = impl_->tree.first_intersection(Ray(o, Vector(d.x(), d.y(), d.z())));
  if (!hit) return std::nullopt;
  Eigen::Vector3d p;
  if (const Point* q = boost::get<Point>(&hit->first)) {
    p = Eigen::Vector3d(q->x(), q->y(), q->z());
  } else if (const Segment* seg = boost::get<Segment>(&hit->first)) {
    // The ray runs in the triangle's plane: the segment end nearer the source is the hit.
    const Eigen::Vector3d a(seg->source().x(), seg->source().y(), seg->source().z());
    const Eigen::Vector3d b(seg->target().x(), seg->target().y(), seg->target().z());
    p = (a - origin).squaredNorm() <= (b - origin).squaredNorm() ? a : b;
  } else {
    return std::nullopt;
  }
  RayHit out;
  out.distance_m = std::max(0.0, (p - origin).dot(d));
  if (out.distance_m > max_distance_m) return std::nullopt;
  out.point = p;
  out.building = impl_->building[static_cast<std::size_t>(hit->second - impl_->triangles.cbegin())];
  return out;
}

std::vector<std::uint8_t> ExactShadow::shaded_batch(const std::vector<Eigen::Vector3d>& points,
                                                    const Eigen::Vector3d& sun_enu) const {
  std::vector<std::uint8_t> out(points.size(), 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, points.size(), 1024),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t i = r.begin(); i != r.end(); ++i) {
                        out[i] = shaded(points[i], sun_enu) ? 1 : 0;
                      }
                    });
  return out;
}

Eigen::AlignedBox3d ExactShadow::bounds() const { return impl_->box; }

std::size_t ExactShadow::triangle_count() const { return impl_->triangles.size(); }

}  // namespace helio::shadow
