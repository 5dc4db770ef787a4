// Raycaster: the city's ExactShadow AABB tree, built on the first query (std::call_once).
#include "helio/server/raycast.hpp"

#include "helio/mapping/errors.hpp"

namespace helio::server {

Raycaster::Raycaster(std::shared_ptr<const mapping::CityMesh> mesh) : mesh_(std::move(mesh)) {
  if (!mesh_) throw RangeError("raycast: no city mesh");
}

Raycaster::~Raycaster() = default;

const shadow::ExactShadow& Raycaster::tree() const {
  std::call_once(once_, [this] { tree_ = std::make_unique<shadow::ExactShadow>(*mesh_); });
  return *tree_;
}

std::size_t Raycaster::triangle_count() const { return tree().triangle_count(); }

std::optional<RayHit> Raycaster::first_hit(const Eigen::Vector3d& origin,
                                           const Eigen::Vector3d& direction,
                                           double max_distance_m) const {
  return tree().first_hit(origin, direction, max_distance_m);
}

}  // namespace helio::server
