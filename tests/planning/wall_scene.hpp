// The planning tests' wall scene: 100 x 60 x 60 m, a 10 m thick wall across y at x in
// [45, 55] up to the top of the map, with a 20 m gap at y in [20, 40] when `gap`. The walls lie
// on lattice cell faces and are thicker than a cell; the sun is overhead, so every free point is
// lit (the prisms reach the top of the map).
#pragma once

#include "helio/planning/prism_scene.hpp"

namespace helio::planning::test {

inline PrismSceneConfig wall_scene(bool gap) {
  PrismSceneConfig c;
  c.bounds = Eigen::AlignedBox3d(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(100, 60, 60));
  if (gap) {
    c.prisms.emplace_back(Eigen::Vector3d(45, 0, 0), Eigen::Vector3d(55, 20, 60));
    c.prisms.emplace_back(Eigen::Vector3d(45, 40, 0), Eigen::Vector3d(55, 60, 60));
  } else {
    c.prisms.emplace_back(Eigen::Vector3d(45, 0, 0), Eigen::Vector3d(55, 60, 60));
  }
  c.sun_direction = Eigen::Vector3d(0, 0, 1);
  return c;
}

}  // namespace helio::planning::test
