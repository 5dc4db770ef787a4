#include "helio/mapping/clearance.hpp"

#include "helio/mapping/errors.hpp"

#include <dynamicEDT3D/dynamicEDTOctomap.h>
#include <octomap/OcTree.h>

#include <algorithm>

namespace helio::mapping {

struct ClearanceMap::Impl {
  std::shared_ptr<const octomap::OcTree> tree;
  std::unique_ptr<DynamicEDTOctomap> edt;
};

ClearanceMap::ClearanceMap(std::shared_ptr<const octomap::OcTree> tree,
                           const Eigen::AlignedBox3d& box, double max_distance_m)
    : impl_(std::make_unique<Impl>()), box_(box), max_distance_(max_distance_m) {
  if (!(max_distance_m > 0) || box.isEmpty()) {
    throw RangeError("clearance map needs a positive maximum distance and a non-empty box");
  }
  impl_->tree = std::move(tree);
  const octomap::point3d lo(static_cast<float>(box.min().x()), static_cast<float>(box.min().y()),
                            static_cast<float>(box.min().z()));
  const octomap::point3d hi(static_cast<float>(box.max().x()), static_cast<float>(box.max().y()),
                            static_cast<float>(box.max().z()));
  // DynamicEDTOctomap takes a non-const tree but only reads it in the constructor and update.
  auto* t = const_cast<octomap::OcTree*>(impl_->tree.get());
  impl_->edt =
      std::make_unique<DynamicEDTOctomap>(static_cast<float>(max_distance_m), t, lo, hi, false);
  impl_->edt->update(true);
}

ClearanceMap::~ClearanceMap() = default;

double ClearanceMap::distance(const Eigen::Vector3d& p) const {
  if (!box_.contains(p)) return -1;
  const float d = impl_->edt->getDistance(octomap::point3d(
      static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z())));
  if (d < 0) return -1;
  return std::min<double>(d, max_distance_);
}

}  // namespace helio::mapping
