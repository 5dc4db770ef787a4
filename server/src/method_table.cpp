// The table of protocol methods and their handlers (docs/protocol.md, "Methods").
#include "method_table.hpp"

#include "helio/mapping/units.hpp"

#include "helio/mapping/bundle.hpp"
#include "helio/server/raycast.hpp"
#include "helio/shadow/shadow_volume.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>

namespace helio::server {
namespace detail {
namespace {

using nlohmann::json;
/// solar_power's batch form polls the time limit once per this many poses.
constexpr std::size_t kPosesPerPoll = 64;

json bounds_json(const Eigen::AlignedBox3d& b) {
  return {{"min", vec3(b.min())}, {"max", vec3(b.max())}};
}

json limits_json(const Limits& l) {
  return {{"max_request_bytes", l.max_request_bytes},
          {"max_batch_points", l.max_batch_points},
          {"max_connections", l.max_connections},
          {"idle_timeout_s", l.idle_timeout_s},
          {"max_request_time_s", number(l.max_request_time_s)},  // null: no limit
          {"max_queued_jobs", l.max_queued_jobs}};
}

void handle_hello(CallContext& c) {
  if (c.args.has("protocol") && c.args.get<long long>("protocol") != kProtocolVersion)
    invalid("params.protocol: this server speaks protocol " + std::to_string(kProtocolVersion));
  json names = json::array();
  for (const MethodSpec& m : method_table()) names.push_back(std::string(m.name));
  c.result = {{"protocol", kProtocolVersion},
              {"server", "helio"},
              {"version", "0.1.0"},
              {"methods", std::move(names)},
              {"authenticated", c.authenticated},
              {"limits", limits_json(c.limits)}};
}

json atlas_slots_json(const BundleInfo::AtlasSlots& s) {
  if (s.count == 0) return nullptr;
  return {{"count", s.count},
          {"start_utc", shadow::format_iso8601(s.first)},
          {"end_utc", shadow::format_iso8601(s.last)},
          {"step_s", s.step_s > 0 ? json(s.step_s) : json(nullptr)}};
}

void handle_info(CallContext& c) {
  json bundle = nullptr;
  if (const auto& b = c.bundle_info) {
    bundle = {
        {"bundle_id", b->bundle_id},
        {"crs", b->crs},
        {"origin",
         {{"lat_deg", b->origin_lat_deg}, {"lon_deg", b->origin_lon_deg}, {"h_m", b->origin_h_m}}},
        {"resolution_m", b->resolution_m},
        {"atlas", b->atlas.empty() ? json(nullptr) : json(b->atlas)},
        {"atlas_slots", atlas_slots_json(b->atlas_slots)},
        {"kind", b->kind}};
    if (b->kind == "city") {
      bundle["tiles"] = b->tiles;
      bundle["tile_size_m"] = b->tile_size_m;
    }
  }
  c.result = {{"protocol", kProtocolVersion},
              {"server", "helio"},
              {"bounds", bounds_json(c.env.bounds())},
              {"bundle", bundle},
              {"limits", limits_json(c.limits)}};
}

void handle_sun(CallContext& c) {
  const shadow::UtcTime t = c.args.get<shadow::UtcTime>("time");
  const shadow::SunPosition s = c.env.sun(t);
  c.result = {{"time_utc", shadow::format_iso8601(t)},
              {"azimuth_deg", number(rad_to_deg(s.azimuth_rad))},
              {"zenith_deg", number(rad_to_deg(s.zenith_rad))},
              {"apparent_zenith_deg", number(rad_to_deg(s.apparent_zenith_rad))},
              {"elevation_deg", number(90.0 - rad_to_deg(s.zenith_rad))},
              {"azimuth_rad", number(s.azimuth_rad)},
              {"zenith_rad", number(s.zenith_rad)},
              {"apparent_zenith_rad", number(s.apparent_zenith_rad)},
              {"direction_enu", vec3(s.direction_enu)},
              {"above_horizon", s.above_horizon()}};
}

/// An environment batch answer, checked to hold one value per input.
template <class Vector>
Vector sized(Vector v, std::size_t n) {
  if (v.size() != n)
    throw RequestError{error_code::kInternalError, "environment returned a wrong batch size"};
  return v;
}

/// occupied, occupancy, clearance: one value per point; the batch form asks the
/// environment's batch query once and answers an array.
template <class One, class Batch>
void per_point(CallContext& c, const char* member, One one, Batch batch) {
  if (c.args.has("point")) {
    c.result = {{member, one(c.args.get<Eigen::Vector3d>("point"))}};
    return;
  }
  const auto& pts = c.args.get<std::vector<Eigen::Vector3d>>("points");
  json values = json::array();
  for (const auto& v : sized(batch(pts), pts.size())) values.push_back(v);
  c.result = {{member, std::move(values)}};
}

void handle_occupied(CallContext& c) {
  per_point(
      c, "occupied", [&](const Eigen::Vector3d& p) { return json(c.env.occupied(p)); },
      [&](const std::vector<Eigen::Vector3d>& pts) { return c.env.occupied_batch(pts); });
}

void handle_occupancy(CallContext& c) {
  const auto name = [](shadow::Occupancy o) { return std::string(shadow::to_string(o)); };
  per_point(
      c, "occupancy", [&](const Eigen::Vector3d& p) { return json(name(c.env.occupancy(p))); },
      [&](const std::vector<Eigen::Vector3d>& pts) {
        std::vector<std::string> out;
        for (const shadow::Occupancy o : sized(c.env.occupancy_batch(pts), pts.size()))
          out.push_back(name(o));
        return out;
      });
}

void handle_clearance(CallContext& c) {
  per_point(
      c, "clearance_m", [&](const Eigen::Vector3d& p) { return number(c.env.clearance(p)); },
      [&](const std::vector<Eigen::Vector3d>& pts) {
        std::vector<json> out;
        for (const double d : sized(c.env.clearance_batch(pts), pts.size()))
          out.push_back(number(d));
        return out;
      });
}

void handle_sunlit(CallContext& c) {
  const shadow::UtcTime t = c.args.get<shadow::UtcTime>("time");
  if (c.args.has("point")) {
    c.result = {{"sunlit", c.env.sunlit(c.args.get<Eigen::Vector3d>("point"), t)}};
    return;
  }
  const auto& pts = c.args.get<std::vector<Eigen::Vector3d>>("points");
  json values = json::array();
  for (const bool b : sized(c.env.sunlit_batch(pts, t), pts.size())) values.push_back(b);
  c.result = {{"sunlit", std::move(values)}};
}

void handle_solar_power(CallContext& c) {
  const shadow::UtcTime t = c.args.get<shadow::UtcTime>("time");
  if (c.args.has("pose")) {
    c.result = {{"power_w", number(c.env.solar_power(c.args.get<shadow::Pose>("pose"), t))}};
    return;
  }
  const auto& poses = c.args.get<std::vector<shadow::Pose>>("poses");
  json values = json::array();
  for (std::size_t i = 0; i < poses.size(); i += kPosesPerPoll) {
    if (c.budget.expired()) time_limit(c.time_limit_message);
    const std::vector<shadow::Pose> chunk(
        poses.begin() + i, poses.begin() + std::min(poses.size(), i + kPosesPerPoll));
    for (const double w : sized(c.env.solar_power_batch(chunk, t), chunk.size()))
      values.push_back(number(w));
  }
  c.result = {{"power_w", std::move(values)}};
}

void handle_raycast(CallContext& c) {
  if (!c.raycaster) unavailable("raycast: the server has no city mesh");
  const double max_d = c.args.has("max_distance_m") ? c.args.get<double>("max_distance_m")
                                                    : std::numeric_limits<double>::infinity();
  const auto hit = c.raycaster->first_hit(c.args.get<Eigen::Vector3d>("origin"),
                                          c.args.get<Eigen::Vector3d>("direction"), max_d);
  if (!hit) {
    c.result = {{"hit", false}};
    return;
  }
  const auto& buildings = c.services.bundle->buildings;
  json id = nullptr;
  if (hit->building < buildings.size()) id = buildings[hit->building].id;
  c.result = {{"hit", true},
              {"distance_m", number(hit->distance_m)},
              {"point", vec3(hit->point)},
              {"building", hit->building},
              {"building_id", id}};
}

/// The building a shadow_volume request names, by index or by source id.
std::uint32_t requested_building(const CallContext& c, const mapping::CityBundle& city) {
  const std::size_t n = city.buildings.size();
  if (c.args.has("building")) {
    const long long b = c.args.get<long long>("building");
    if (b >= static_cast<long long>(n))
      invalid("params.building: expected a building index 0.." + std::to_string(n) +
              " (exclusive)");
    return static_cast<std::uint32_t>(b);
  }
  const auto& want = c.args.get<std::string>("building_id");
  for (std::size_t i = 0; i < n; ++i)
    if (city.buildings[i].id == want) return static_cast<std::uint32_t>(i);
  invalid("params.building_id: no building '" + want + "'");
}

json shadow_volume_json(const shadow::ShadowVolume& v, shadow::UtcTime t) {
  json verts = json::array(), tris = json::array();
  for (const auto& p : v.vertices) verts.push_back(vec3(p));
  for (const auto& tri : v.triangles) tris.push_back({tri[0], tri[1], tri[2]});
  return {{"building", v.building},
          {"building_id", v.building_id},
          {"time_utc", shadow::format_iso8601(t)},
          {"status", shadow::to_string(v.status)},
          {"valid", v.valid()},
          {"closed", v.closed},
          {"self_intersecting", v.self_intersecting},
          {"bounds_volume", v.bounds_volume},
          {"building_repaired", v.building_repaired},
          {"includes_building", v.includes_building},
          {"volume_m3", number(v.volume_m3)},
          {"sun_azimuth_deg", number(rad_to_deg(v.sun_azimuth_rad))},
          {"sun_elevation_deg", number(rad_to_deg(v.sun_elevation_rad))},
          {"sun_direction_enu", vec3(v.sun_direction_enu)},
          {"ground_z_m", number(v.ground_z_m)},
          {"sweep_length_m", number(v.sweep_length_m)},
          {"vertices", std::move(verts)},
          {"triangles", std::move(tris)}};
}

void handle_shadow_volume(CallContext& c) {
  if (!c.services.bundle) unavailable("shadow_volume: the server has no city mesh");
  const mapping::CityBundle& city = *c.services.bundle;
  const std::uint32_t b = requested_building(c, city);
  const shadow::UtcTime t = c.args.get<shadow::UtcTime>("time");
  shadow::ShadowVolumeOptions o;
  if (c.args.has("max_length_m")) o.max_length_m = c.args.get<double>("max_length_m");
  if (c.args.has("ground_z_m")) o.ground_z_m = c.args.get<double>("ground_z_m");
  // Polled by the construction between its exact Boolean steps (a complex building takes
  // seconds); a cancelled building comes back kCancelled.
  const RequestBudget& budget = c.budget;
  o.should_stop = [&budget] { return budget.expired(); };
  std::vector<std::string> ids(city.buildings.size());
  for (std::size_t i = 0; i < ids.size(); ++i) ids[i] = city.buildings[i].id;
  auto volumes = shadow::compute_shadow_volumes(city.mesh, c.env.sun(t), t, o, {b}, ids);
  if (volumes.size() != 1)
    throw RequestError{error_code::kInternalError, "shadow volume: no result"};
  const shadow::ShadowVolume& v = volumes.front();
  if (v.status == shadow::ShadowVolumeStatus::kCancelled || c.budget.expired())
    time_limit(c.time_limit_message);
  const std::string who =
      "building " + std::to_string(b) + (v.building_id.empty() ? "" : " (" + v.building_id + ")");
  if (v.status == shadow::ShadowVolumeStatus::kSunBelowHorizon)
    unavailable("shadow_volume: " + who + ": the sun is below the horizon at " +
                shadow::format_iso8601(t));
  if (v.status == shadow::ShadowVolumeStatus::kFailed)
    unavailable("shadow_volume: " + who + ": " +
                (v.problem.empty() ? std::string("construction failed") : v.problem));
  c.result = shadow_volume_json(v, t);
}

using K = ParamKind;
using N = ParamNeed;

constexpr ParamSpec kHelloParams[] = {{"token", K::string, N::optional},
                                      {"protocol", K::integer, N::optional},
                                      {"client", K::string, N::optional}};
constexpr ParamSpec kPointParams[] = {{"point", K::point, N::one_of},
                                      {"points", K::points, N::one_of}};
constexpr ParamSpec kSunParams[] = {{"time", K::time, N::required}};
constexpr ParamSpec kSunlitParams[] = {{"point", K::point, N::one_of},
                                       {"points", K::points, N::one_of},
                                       {"time", K::time, N::required}};
constexpr ParamSpec kSolarParams[] = {
    {"pose", K::pose, N::one_of}, {"poses", K::poses, N::one_of}, {"time", K::time, N::required}};
constexpr ParamSpec kRaycastParams[] = {{"origin", K::point, N::required},
                                        {"direction", K::direction, N::required},
                                        {"max_distance_m", K::positive, N::optional}};
constexpr ParamSpec kShadowVolumeParams[] = {{"building", K::index, N::one_of},
                                             {"building_id", K::string, N::one_of},
                                             {"time", K::time, N::required},
                                             {"max_length_m", K::positive, N::optional},
                                             {"ground_z_m", K::finite, N::optional}};
// A scenario without its world (docs/scenarios.md); planning's reader checks the sections.
constexpr ParamSpec kPlanParams[] = {
    {"name", K::string, N::optional},    {"description", K::string, N::optional},
    {"vehicle", K::object, N::optional}, {"planning", K::object, N::optional},
    {"mission", K::object, N::required}, {"privacy", K::object, N::optional},
    {"margin_m", K::finite, N::optional}};

using C = MethodCost;
const std::array<MethodSpec, 11> kTable{{
    {"hello", C::fast, kHelloParams, handle_hello, nullptr, ""},
    {"info", C::fast, {}, handle_info, nullptr, ""},
    {"sun", C::fast, kSunParams, handle_sun, nullptr, "(--time)"},
    {"occupied", C::fast, kPointParams, handle_occupied, fast_occupied, "X Y Z [X Y Z ...]"},
    {"occupancy", C::fast, kPointParams, handle_occupancy, nullptr, "X Y Z [X Y Z ...]"},
    {"clearance", C::slow_until_clearance_ready, kPointParams, handle_clearance, nullptr,
     "X Y Z [X Y Z ...]"},
    {"sunlit", C::fast, kSunlitParams, handle_sunlit, fast_sunlit, "X Y Z [X Y Z ...] (--time)"},
    {"solar_power", C::slow_batch, kSolarParams, handle_solar_power, nullptr,
     "X Y Z [HEADING_DEG [BANK_DEG [PITCH_DEG]]] (--time)"},
    {"raycast", C::fast, kRaycastParams, handle_raycast, nullptr, "X Y Z DX DY DZ [MAX_DISTANCE]"},
    {"shadow_volume", C::slow, kShadowVolumeParams, handle_shadow_volume, nullptr,
     "BUILDING (--time)"},
    {"plan", C::slow, kPlanParams, handle_plan, nullptr, "REQUEST.json"},
}};

}  // namespace

json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json vec3(const Eigen::Vector3d& v) {
  return json::array({number(v.x()), number(v.y()), number(v.z())});
}

bool runs_on_worker(const MethodSpec& method, const Args& args, const CityServices& services) {
  switch (method.cost) {
    case MethodCost::fast:
      return false;
    case MethodCost::slow:
      return true;
    case MethodCost::slow_batch:
      for (const ParamSpec& p : method.params)
        if (p.kind == ParamKind::poses && args.has(p.key)) return true;
      return false;
    case MethodCost::slow_until_clearance_ready:
      return services.clearance_ready && !services.clearance_ready();
  }
  return true;
}

}  // namespace detail

std::span<const MethodSpec> method_table() { return detail::kTable; }

const MethodSpec* find_method(std::string_view name) {
  for (const MethodSpec& m : detail::kTable)
    if (m.name == name) return &m;
  return nullptr;
}

const ParamSpec* find_param(const MethodSpec& method, std::string_view key) {
  for (const ParamSpec& p : method.params)
    if (p.key == key) return &p;
  return nullptr;
}

}  // namespace helio::server
