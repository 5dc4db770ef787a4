// Checks that every importer's tests make of a SourceModel (importers.hpp): usable meshes, and
// buildings counted as the source counts them.
#pragma once

#include "helio/mapping/importers.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstddef>
#include <set>
#include <string>

namespace helio::mapping::test {

/// Every building is a usable mesh: at least a tetrahedron's worth of triangles, all indices
/// valid, all coordinates finite.
inline void expect_sane_meshes(const SourceModel& m) {
  for (const Building& b : m.buildings) {
    EXPECT_GE(b.triangles.size(), 4u) << b.id;
    for (const auto& t : b.triangles) {
      for (auto i : t) ASSERT_LT(i, b.vertices.size()) << b.id;
    }
    for (const auto& v : b.vertices) ASSERT_TRUE(v.allFinite()) << b.id;
  }
}

/// Buildings as the source counts them: an entry without parent, or the parent of a part.
inline std::set<std::string> root_ids(const SourceModel& m) {
  std::set<std::string> ids;
  for (const Building& b : m.buildings) ids.insert(b.parent_id.empty() ? b.id : b.parent_id);
  return ids;
}

/// How many entries are parts of a building (have a parent).
inline std::size_t parts(const SourceModel& m) {
  return static_cast<std::size_t>(
      std::count_if(m.buildings.begin(), m.buildings.end(),
                    [](const Building& b) { return !b.parent_id.empty(); }));
}

}  // namespace helio::mapping::test
