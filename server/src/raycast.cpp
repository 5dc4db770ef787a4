// Raycaster: CGAL AABB tree (Epick) over the city mesh's triangles; first_intersection gives
// the hit nearest to the ray's source.
#include "helio/server/raycast.hpp"

#include "helio/mapping/errors.hpp"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include <cmath>
#include <string>
#include <vector>

namespace helio::server {

namespace {
using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Triangle = K::Triangle_3;
using TriIt = std::vector<Triangle>::const_iterator;
using Primitive = CGAL::AABB_triangle_primitive<K, TriIt>;
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<K, Primitive>>;

K::Point_3 pt(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }
Eigen::Vector3d vec(const K::Point_3& p) { return {p.x(), p.y(), p.z()}; }
}  // namespace

struct Raycaster::Impl {
  std::vector<Triangle> triangles;
  std::vector<std::uint32_t> building;  // parallel to triangles
  Tree tree;
};

Raycaster::Raycaster(std::shared_ptr<const mapping::CityMesh> mesh) : mesh_(std::move(mesh)) {
  if (!mesh_) throw RangeError("raycast: no city mesh");
}

Raycaster::~Raycaster() = default;

void Raycaster::build() const {
  std::call_once(once_, [this] {
    auto impl = std::make_unique<Impl>();
    const auto& m = *mesh_;
    impl->triangles.reserve(m.triangles.size());
    for (std::size_t i = 0; i < m.triangles.size(); ++i) {
      const auto& t = m.triangles[i];
      if (t[0] >= m.vertices.size() || t[1] >= m.vertices.size() || t[2] >= m.vertices.size())
        throw RangeError("raycast: triangle " + std::to_string(i) + " has a vertex index out of range");
      Triangle tri(pt(m.vertices[t[0]]), pt(m.vertices[t[1]]), pt(m.vertices[t[2]]));
      if (tri.is_degenerate()) continue;
      impl->triangles.push_back(tri);
      impl->building.push_back(i < m.triangle_building.size() ? m.triangle_building[i] : 0);
    }
    impl->tree.insert(impl->triangles.begin(), impl->triangles.end());
    impl->tree.build();
    impl_ = std::move(impl);
  });
}

std::size_t Raycaster::triangle_count() const {
  build();
  return impl_->triangles.size();
}

std::optional<RayHit> Raycaster::first_hit(const Eigen::Vector3d& origin,
                                           const Eigen::Vector3d& direction,
                                           double max_distance_m) const {
  if (!origin.allFinite()) throw RangeError("raycast: origin must be finite");
  const double n = direction.norm();
  if (!direction.allFinite() || !(n > 0)) throw RangeError("raycast: direction must be finite and non-zero");
  if (!(max_distance_m > 0)) throw RangeError("raycast: max_distance_m must be > 0");
  build();
  if (impl_->triangles.empty()) return std::nullopt;
  const Eigen::Vector3d d = direction / n;
  const K::Ray_3 ray(pt(origin), K::Vector_3(d.x(), d.y(), d.z()));
  const auto hit = impl_->tree.first_intersection(ray);
  if (!hit) return std::nullopt;
  Eigen::Vector3d p;
  if (const K::Point_3* q = boost::get<K::Point_3>(&hit->first)) {
    p = vec(*q);
  } else if (const K::Segment_3* s = boost::get<K::Segment_3>(&hit->first)) {
    // The ray runs in the triangle's plane: the segment end nearer the source is the hit.
    const Eigen::Vector3d a = vec(s->source()), b = vec(s->target());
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

}  // namespace helio::server
