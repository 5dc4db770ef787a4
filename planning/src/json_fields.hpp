// Checked reads of JSON fields for scene and scenario files: each error names the file
// (`where`) and the field. Private to planning/src.
#pragma once

#include "helio/mapping/errors.hpp"
#include "helio/planning/privacy.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <cmath>
#include <string>

namespace helio::planning::json_fields {

inline double number(const nlohmann::json& j, const std::string& where, const std::string& field) {
  if (!j.is_number()) throw InputError(where + ": field '" + field + "' must be a number");
  const double v = j.get<double>();
  if (!std::isfinite(v)) throw RangeError(where + ": field '" + field + "' is not finite");
  return v;
}

inline Eigen::Vector3d vec3(const nlohmann::json& j, const std::string& where,
                            const std::string& field) {
  if (!j.is_array() || j.size() != 3)
    throw InputError(where + ": field '" + field + "' must be an array of 3 numbers");
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) v[i] = number(j[i], where, field + "[" + std::to_string(i) + "]");
  return v;
}

inline Eigen::AlignedBox3d box(const nlohmann::json& j, const std::string& where,
                               const std::string& field) {
  if (!j.is_object() || !j.contains("min") || !j.contains("max"))
    throw InputError(where + ": field '" + field + "' must be an object with 'min' and 'max'");
  const auto lo = vec3(j["min"], where, field + ".min"), hi = vec3(j["max"], where, field + ".max");
  if ((hi.array() <= lo.array()).any())
    throw RangeError(where + ": field '" + field + "' has max <= min");
  return {lo, hi};
}

/// The `privacy` object of a scene or scenario: c1_m, c2_m and the region centres, validated.
inline PrivacyModel privacy(const nlohmann::json& p, const std::string& where) {
  if (!p.is_object()) throw InputError(where + ": field 'privacy' must be an object");
  if (!p.contains("c1_m") || !p.contains("c2_m") || !p.contains("centers"))
    throw InputError(where + ": field 'privacy' needs 'c1_m', 'c2_m' and 'centers'");
  PrivacyModel pm;
  pm.c1_m = number(p["c1_m"], where, "privacy.c1_m");
  pm.c2_m = number(p["c2_m"], where, "privacy.c2_m");
  if (!p["centers"].is_array()) throw InputError(where + ": field 'privacy.centers' must be an array");
  for (std::size_t i = 0; i < p["centers"].size(); ++i)
    pm.centers.push_back(vec3(p["centers"][i], where, "privacy.centers[" + std::to_string(i) + "]"));
  pm.validate(where + " (privacy)");
  return pm;
}

}  // namespace helio::planning::json_fields
