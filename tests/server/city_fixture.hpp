// A hand-made city for the raycast / shadow_volume / plan tests: one box building
// [10, 20] x [10, 20] x [0, 30] m (the BoxEnv building) as a closed, outward-oriented
// 12-triangle mesh, id "box".
#pragma once

#include "helio/mapping/bundle.hpp"

#include <memory>

namespace helio::server::test {

inline std::shared_ptr<const mapping::CityBundle> box_city() {
  auto c = std::make_shared<mapping::CityBundle>();
  mapping::Building b;
  b.id = "box";
  b.height_m = 30;
  auto& m = c->mesh;
  for (int i = 0; i < 8; ++i)
    m.vertices.emplace_back(i & 1 ? 20.0 : 10.0, i & 2 ? 20.0 : 10.0, i & 4 ? 30.0 : 0.0);
  // Faces as quads (counter-clockwise seen from outside), split in two triangles each.
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    m.triangles.push_back({std::uint32_t(q[0]), std::uint32_t(q[1]), std::uint32_t(q[2])});
    m.triangles.push_back({std::uint32_t(q[0]), std::uint32_t(q[2]), std::uint32_t(q[3])});
  }
  m.triangle_building.assign(m.triangles.size(), 0);
  b.vertices = m.vertices;
  b.triangles = m.triangles;
  c->buildings.push_back(b);
  c->metadata.origin.lat_deg = 52.0;
  c->metadata.origin.lon_deg = 13.4;
  c->metadata.origin.h_m = 40.0;
  return c;
}

}  // namespace helio::server::test
