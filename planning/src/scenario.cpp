#include "helio/planning/scenario.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/mapping/georeference.hpp"
#include "helio/mapping/json_reader.hpp"
#include "helio/planning/planner_registry.hpp"
#include "helio/shadow/time.hpp"

#include <nlohmann/json.hpp>

#include <cmath>

namespace helio::planning {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

// Largest geographic longitude accepted: some data sets use 0 .. 360 degrees.
constexpr double kMaxLongitudeDeg = 360;
// Voxel size of an in-memory city import, m (below 5 cm the OctoMap explodes).
constexpr JsonRange kImportResolutionM{0.05, 10};

fs::path resolve(const fs::path& base, const std::string& p) {
  const fs::path q(p);
  return q.is_absolute() ? q : (base / q).lexically_normal();
}

Eigen::AlignedBox3d read_box(const json& j, const std::string& source, const std::string& path) {
  const JsonReader r(j, source, path, {"min", "max"});
  const Eigen::Vector3d lo = json_vec3(r.require("min"), source, r.path_of("min"));
  const Eigen::Vector3d hi = json_vec3(r.require("max"), source, r.path_of("max"));
  if ((hi.array() <= lo.array()).any()) r.range_error("max", "must exceed min on every axis");
  return {lo, hi};
}

ScenarioPoint read_point(const JsonReader& parent, std::string_view key) {
  const json& j = parent.require(key);
  ScenarioPoint p;
  if (j.is_array()) {
    p.local = json_vec3(j, parent.source(), parent.path_of(key));
    return p;
  }
  if (!j.is_object())
    parent.input_error(key,
                       "must be [x, y, z] (local metres), {\"lat\", \"lon\", \"h\"} or "
                       "{\"crs\": [easting, northing, height]}");
  const JsonReader r = parent.object(key, {"lat", "lon", "h", "crs"});
  if (r.has("crs")) {
    if (r.has("lat") || r.has("lon") || r.has("h"))
      r.input_error("crs", "give either 'crs' or 'lat'/'lon'/'h', not both");
    p.crs = json_vec3(r.require("crs"), r.source(), r.path_of("crs"));
    return p;
  }
  mapping::GeoPoint g;
  r.require("lat");
  r.require("lon");
  r.read("lat", g.lat_deg, JsonRange::closed(-90, 90));
  r.read("lon", g.lon_deg, JsonRange::closed(-180, kMaxLongitudeDeg));
  r.read("h", g.h_m);
  p.geo = g;
  return p;
}

/// "sun": a fixed point or direction (either may be absent: the ephemeris).
struct FixedSun {
  std::optional<Eigen::Vector3d> point, direction;
};

FixedSun read_sun(const JsonReader& root) {
  FixedSun sun;
  if (!root.has("sun")) return sun;
  const JsonReader r = root.object("sun", {"point", "direction"});
  if (r.has("point") == r.has("direction"))
    r.input_error("", "needs exactly one of 'point' and 'direction'");
  Eigen::Vector3d v;
  if (r.read("point", v)) sun.point = v;
  if (r.read("direction", v)) {
    if (!(v.norm() > 0)) r.range_error("direction", "must be non-zero");
    sun.direction = v.normalized();
  }
  return sun;
}

CitySource read_city(const JsonReader& root, const fs::path& base_dir) {
  CitySource cs;
  const json& c = root.require("city");
  if (c.is_string()) {
    cs.bundle = resolve(base_dir, c.get<std::string>());
    return cs;
  }
  if (!c.is_object()) root.input_error("city", "must be a bundle path or an object");
  const JsonReader r = root.object(
      "city", {"city", "margin_m", "bundle", "import", "resolution", "atlas", "shadow_mode"});
  std::string text;
  if (r.read("city", text)) {
    cs.city = resolve(base_dir, text);
    for (const char* k : {"bundle", "import", "resolution"})
      if (r.has(k)) r.input_error(k, "is for a single bundle; 'city' names a tiled city");
  }
  double margin = 0;
  if (r.read("margin_m", margin, JsonRange::positive())) {
    if (cs.city.empty()) r.input_error("margin_m", "needs a tiled city ('city')");
    cs.margin_m = margin;
  }
  if (r.read("bundle", text)) cs.bundle = resolve(base_dir, text);
  if (r.read("import", text)) cs.import_file = resolve(base_dir, text);
  if (r.read("atlas", text)) cs.atlas = resolve(base_dir, text);
  r.read("resolution", cs.import_resolution_m, kImportResolutionM);
  r.read_choice("shadow_mode", cs.shadow_mode,
                {{"atlas", shadow::ShadowMode::atlas}, {"exact", shadow::ShadowMode::exact}});
  if (cs.city.empty() && cs.bundle.empty() && cs.import_file.empty())
    r.input_error("", "needs 'city', 'bundle' or 'import'");
  return cs;
}

void read_city_scene(const JsonReader& root, const FixedSun& sun, const fs::path& base_dir,
                     MissionScenario& s) {
  if (root.has("prisms")) root.input_error("prisms", "needs a prism scene ('bounds'), not 'city'");
  if (sun.point) root.input_error("sun.point", "is for prism scenes; a city takes 'sun.direction'");
  s.city = read_city(root, base_dir);
  s.fixed_sun_enu = sun.direction;
  const VehicleParams& v = s.request.vehicle;
  s.solar.panel = v.panel;
  if (const json* solar = root.get("solar")) {
    try {
      from_json(*solar, s.solar);
    } catch (const Error& e) {
      root.input_error("solar", e.what());
    }
  }
}

void read_prism_scene(const JsonReader& root, const FixedSun& sun, MissionScenario& s) {
  if (root.has("solar")) root.input_error("solar", "needs a 'city' scene");
  if (!sun.point && !sun.direction)
    root.input_error("sun", "a prism scene needs 'point' or 'direction'");
  PrismSceneConfig pc;
  pc.bounds = read_box(root.require("bounds"), root.source(), "bounds");
  if (root.has("prisms")) {
    const json& list = root.array("prisms");
    for (std::size_t i = 0; i < list.size(); ++i)
      pc.prisms.push_back(read_box(list[i], root.source(), "prisms[" + std::to_string(i) + "]"));
  }
  pc.sun_point = sun.point;
  if (sun.direction) pc.sun_direction = *sun.direction;
  const VehicleParams& v = s.request.vehicle;
  pc.panel = v.panel;
  s.prisms = pc;
}

// The "planning" object (docs/scenarios.md), one row a key: its allowed keys and its reads.
const std::vector<JsonField<PlanRequest>> kPlanningFields{
    json_field<&PlanRequest::resolution_m>("resolution_m", JsonRange::positive()),
    json_field<&PlanRequest::clearance_m>("clearance_m", JsonRange::non_negative()),
    {"objective",
     [](const JsonReader& p, const JsonField<PlanRequest>& f, PlanRequest& r) {
       p.read_choice(f.key, r.objective,
                     {{"energy", Objective::Energy},
                      {"time", Objective::Time},
                      {"distance", Objective::Length},
                      {"length", Objective::Length},
                      {"privacy", Objective::Privacy}});
     }},
    json_field<&PlanRequest::planner>("planner"),
    {"time_model",
     [](const JsonReader& p, const JsonField<PlanRequest>& f, PlanRequest& r) {
       p.read_choice(f.key, r.time_model,
                     {{"static", TimeModel::Static}, {"exact", TimeModel::Exact}});
     }},
    json_field<&PlanRequest::seed>("seed")};

// The search limits, in the same "planning" object.
const std::vector<JsonField<PlanLimits>> kLimitFields{
    json_field<&PlanLimits::max_labels>("max_labels"),
    json_field<&PlanLimits::max_expansions>("max_expansions"),
    json_field<&PlanLimits::max_privacy_steps>("max_privacy_steps"),
    json_field<&PlanLimits::max_planning_time_s>("max_planning_time_s", JsonRange::positive()),
    json_field<&PlanLimits::max_flight_time_s>("max_flight_time_s", JsonRange::non_negative()),
    json_field<&PlanLimits::sampling_time_s>("sampling_time_s", JsonRange::positive())};

void read_planning(const JsonReader& root, PlanRequest& r) {
  if (!root.has("planning")) return;
  std::vector<std::string_view> keys = keys_of(kPlanningFields);
  for (const std::string_view k : keys_of(kLimitFields)) keys.push_back(k);
  const JsonReader p = root.object("planning", keys);
  read_fields(p, kPlanningFields, r);
  read_fields(p, kLimitFields, r.limits);
}

void read_mission(const JsonReader& root, MissionScenario& s) {
  const JsonReader m = root.object("mission", {"start", "goal", "departure", "departure_unix_s"});
  s.start = read_point(m, "start");
  s.goal = read_point(m, "goal");
  std::string iso;
  if (m.read("departure", iso)) {
    try {
      s.request.departure = shadow::parse_iso8601(iso);
    } catch (const RangeError& e) {
      m.range_error("departure", e.what());
    }
    s.departure_given = true;
  } else if (m.read("departure_unix_s", s.request.departure.unix_s)) {
    s.departure_given = true;
  }
}

PrivacyModel read_privacy(const JsonReader& root) {
  const JsonReader p = root.object("privacy", {"c1_m", "c2_m", "centers"});
  PrivacyModel pm;
  p.require("c1_m");
  p.require("c2_m");
  p.read("c1_m", pm.c1_m, JsonRange::positive());
  p.read("c2_m", pm.c2_m, JsonRange::positive());
  const json& centers = p.array("centers");
  for (std::size_t i = 0; i < centers.size(); ++i)
    pm.centers.push_back(
        json_vec3(centers[i], p.source(), p.path_of("centers") + "[" + std::to_string(i) + "]"));
  pm.validate(p.where(""));
  return pm;
}

}  // namespace

std::vector<std::string> applicable_planners(const PlanRequest& r) {
  std::vector<std::string> out;
  for (const auto& p : planner_registry())
    if (p.compared && (!p.needs_privacy || r.privacy)) out.emplace_back(p.name);
  return out;
}

Objective parse_objective(const std::string& name, const std::string& where) {
  if (name == "energy") return Objective::Energy;
  if (name == "time") return Objective::Time;
  if (name == "distance" || name == "length") return Objective::Length;
  if (name == "privacy") return Objective::Privacy;
  throw RangeError(where + ": unknown objective '" + name +
                   "' (energy, time, distance or privacy)");
}

MissionScenario parse_mission_scenario(const json& j, const std::string& source,
                                       const fs::path& base_dir) {
  const JsonReader root(j, source, "",
                        {"name", "description", "bounds", "sun", "prisms", "vehicle", "planning",
                         "mission", "privacy", "city", "solar"});
  MissionScenario s;
  s.file = source;
  root.read("name", s.name);
  root.read("description", s.description);
  PlanRequest& r = s.request;
  if (const json* v = root.get("vehicle"))
    r.vehicle = vehicle_params_from_json(*v, source, "vehicle");
  const FixedSun sun = read_sun(root);
  if (root.has("city") == root.has("bounds"))
    root.input_error("", root.has("city")
                             ? "give either 'city' or 'bounds' (a prism scene), not both"
                             : "missing 'city' (a real city) or 'bounds' (a prism scene)");
  if (root.has("city"))
    read_city_scene(root, sun, base_dir, s);
  else
    read_prism_scene(root, sun, s);
  read_planning(root, r);
  read_mission(root, s);
  if (s.city && !s.fixed_sun_enu && !s.departure_given)
    root.input_error("mission.departure",
                     "a city scene needs it (ISO 8601 with offset) or a "
                     "fixed 'sun.direction'");
  if (root.has("privacy")) r.privacy = read_privacy(root);
  resolve_planner(r.planner, r.objective, r.privacy.has_value(), root.where("planning.planner"));
  return s;
}

MissionScenario load_mission_scenario(const fs::path& file) {
  return parse_mission_scenario(read_json_file(file), file.string(), file.parent_path());
}

ScenarioWorld prism_world(const PrismSceneConfig& prisms) {
  ScenarioWorld w;
  w.prisms = prisms;
  w.env = std::make_shared<PrismScene>(prisms);
  w.note = "synthetic prism scene (" + std::to_string(prisms.prisms.size()) + " prisms)";
  return w;
}

PlanRequest make_request(const MissionScenario& s, const ScenarioWorld& w) {
  PlanRequest r = s.request;
  std::optional<mapping::Georeference> geo;
  auto resolve_point = [&](const ScenarioPoint& p, const std::string& field) -> Eigen::Vector3d {
    if (p.local) return *p.local;
    if (p.crs) {
      if (w.crs.empty() || !w.origin)
        throw RangeError(s.file + ": " + field +
                         ": 'crs' positions need a tiled city scene ('city': {\"city\": DIR})");
      return mapping::Georeference(w.crs, *w.origin).to_local(*p.crs);
    }
    if (!w.origin)
      throw RangeError(s.file + ": " + field +
                       ": is geographic but the scene has no georeference (give local metres)");
    if (!geo) geo.emplace("EPSG:4326", *w.origin);
    return geo->geographic_to_local(*p.geo);
  };
  r.start = resolve_point(s.start, "mission.start");
  r.goal = resolve_point(s.goal, "mission.goal");
  return r;
}

}  // namespace helio::planning
