// Request parsing, validation and dispatch of the wire protocol (docs/protocol.md).
#include "helio/server/protocol.hpp"

#include "helio/server/fast_path.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/planning/plan.hpp"
#include "helio/planning/scenario.hpp"
#include "helio/server/raycast.hpp"
#include "helio/shadow/shadow_volume.hpp"
#include "helio/shadow/time.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <exception>
#include <algorithm>
#include <initializer_list>
#include <limits>
#include <new>
#include <string>
#include <utility>
#include <vector>

namespace helio::server {

/// The parsed request, kept until a worker runs it.
struct SlowCall {
  nlohmann::json id;
  std::string method;
  nlohmann::json params;
};

namespace {

using nlohmann::json;
constexpr double kDeg = 3.14159265358979323846 / 180.0;

/// A client mistake: becomes an error reply with this code.
struct RequestError {
  int code;
  std::string message;
};

[[noreturn]] void invalid(std::string message) {
  throw RequestError{error_code::kInvalidParams, std::move(message)};
}

/// Deepest nesting of arrays/objects in `text`, outside strings. nlohmann's parser recurses,
/// so a line of a million '[' must be refused before it is parsed.
std::size_t nesting_depth(std::string_view text, std::size_t limit) {
  std::size_t depth = 0, deepest = 0;
  bool in_string = false, escaped = false;
  for (const char c : text) {
    if (in_string) {
      if (escaped) escaped = false;
      else if (c == '\\') escaped = true;
      else if (c == '"') in_string = false;
      continue;
    }
    if (c == '"') in_string = true;
    else if (c == '[' || c == '{') {
      if (++depth > deepest) deepest = depth;
      if (deepest > limit) return deepest;
    } else if ((c == ']' || c == '}') && depth > 0) {
      --depth;
    }
  }
  return deepest;
}

std::string dump(const json& j) {
  // Replace rather than throw on invalid UTF-8 (an id or method echoed back).
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}

std::string error_reply(const json& id, int code, const std::string& message) {
  return dump(json{{"jsonrpc", "2.0"},
                   {"id", id},
                   {"error", {{"code", code}, {"message", message}}}});
}

/// A double for the reply; non-finite values become null (JSON has no NaN).
json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json vec3(const Eigen::Vector3d& v) { return json::array({number(v.x()), number(v.y()), number(v.z())}); }

void check_keys(const json& params, std::initializer_list<const char*> allowed) {
  for (const auto& [key, value] : params.items()) {
    bool ok = false;
    for (const char* a : allowed) ok = ok || key == a;
    if (!ok) invalid("params." + key + ": unknown parameter");
  }
}

double finite_number(const json& j, const std::string& where) {
  if (!j.is_number()) invalid(where + ": expected a number");
  const double v = j.get<double>();
  if (!std::isfinite(v)) invalid(where + ": not finite");
  return v;
}

Eigen::Vector3d point(const json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 3) invalid(where + ": expected [x, y, z] (3 numbers, metres)");
  return {finite_number(j[0], where + "[0]"), finite_number(j[1], where + "[1]"),
          finite_number(j[2], where + "[2]")};
}

shadow::UtcTime time_param(const json& params) {
  if (!params.contains("time")) invalid("params.time: missing (ISO 8601 with an offset)");
  const json& t = params["time"];
  if (t.is_string()) {
    try {
      return shadow::parse_iso8601(t.get<std::string>());
    } catch (const helio::Error& e) {
      invalid(std::string("params.time: ") + e.what());
    }
  }
  if (t.is_number()) {
    const double unix_s = finite_number(t, "params.time");
    // Years 0001 to 9999, as ISO 8601 strings can express.
    if (unix_s < -62135596800.0 || unix_s > 253402300799.0)
      invalid("params.time: POSIX seconds outside the years 0001 to 9999");
    return shadow::UtcTime{unix_s};
  }
  invalid("params.time: expected an ISO 8601 string (or POSIX seconds)");
}

/// "point": [x,y,z] or "points": [[x,y,z], ...]; exactly one. Returns true for the batch form.
bool points_param(const json& params, std::size_t max_batch, std::vector<Eigen::Vector3d>& out) {
  const bool one = params.contains("point"), many = params.contains("points");
  if (one == many) invalid("params: give exactly one of \"point\" and \"points\"");
  if (one) {
    out.push_back(point(params["point"], "params.point"));
    return false;
  }
  const json& arr = params["points"];
  if (!arr.is_array()) invalid("params.points: expected an array of [x, y, z]");
  if (arr.size() > max_batch)
    invalid("params.points: " + std::to_string(arr.size()) + " points, more than the limit " +
            std::to_string(max_batch));
  out.reserve(arr.size());
  for (std::size_t i = 0; i < arr.size(); ++i)
    out.push_back(point(arr[i], "params.points[" + std::to_string(i) + "]"));
  return true;
}

double angle(const json& pose, const std::string& where, const char* name) {
  const std::string deg = std::string(name) + "_deg", rad = std::string(name) + "_rad";
  const bool has_deg = pose.contains(deg), has_rad = pose.contains(rad);
  if (has_deg && has_rad) invalid(where + ": give only one of " + deg + " and " + rad);
  if (has_rad) return finite_number(pose[rad], where + "." + rad);
  if (has_deg) return finite_number(pose[deg], where + "." + deg) * kDeg;
  return 0.0;
}

shadow::Pose pose_param(const json& j, const std::string& where) {
  if (!j.is_object()) invalid(where + ": expected an object {position, heading_deg, ...}");
  for (const auto& [key, value] : j.items()) {
    static const char* const kAllowed[] = {"position", "heading_deg", "heading_rad", "bank_deg",
                                           "bank_rad", "pitch_deg",   "pitch_rad"};
    bool ok = false;
    for (const char* a : kAllowed) ok = ok || key == a;
    if (!ok) invalid(where + "." + key + ": unknown field");
  }
  if (!j.contains("position")) invalid(where + ".position: missing");
  shadow::Pose pose;
  pose.position = point(j["position"], where + ".position");
  pose.heading_rad = angle(j, where, "heading");
  pose.bank_rad = angle(j, where, "bank");
  pose.pitch_rad = angle(j, where, "pitch");
  return pose;
}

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

const char* const kMethods[] = {"hello",     "info",          "sun",    "occupied",
                                "occupancy", "clearance",     "sunlit", "solar_power",
                                "raycast",   "shadow_volume", "plan"};

/// Poses per solar_power_batch call of a `solar_power` batch request; the time limit is
/// checked between chunks (64 poses: well under a second on a city with exact shadows).
constexpr std::size_t kPoseChunk = 64;

/// An environment batch answer, checked to hold one value per input.
template <class Vector>
Vector sized(Vector v, std::size_t n) {
  if (v.size() != n)
    throw RequestError{error_code::kInternalError, "environment returned a wrong batch size"};
  return v;
}

[[noreturn]] void unavailable(std::string message) {
  throw RequestError{error_code::kUnavailable, std::move(message)};
}

double optional_positive(const json& params, const char* key, double fallback) {
  if (!params.contains(key)) return fallback;
  const double v = finite_number(params[key], std::string("params.") + key);
  if (!(v > 0)) invalid(std::string("params.") + key + ": must be > 0");
  return v;
}

json raycast_result(const Raycaster& rc, const mapping::CityBundle& city, const json& params) {
  check_keys(params, {"origin", "direction", "max_distance_m"});
  if (!params.contains("origin")) invalid("params.origin: missing ([x, y, z], metres)");
  if (!params.contains("direction")) invalid("params.direction: missing ([dx, dy, dz])");
  const Eigen::Vector3d o = point(params["origin"], "params.origin");
  const Eigen::Vector3d d = point(params["direction"], "params.direction");
  if (!(d.norm() > 0)) invalid("params.direction: must be non-zero");
  const double max_d = optional_positive(params, "max_distance_m", std::numeric_limits<double>::infinity());
  const auto hit = rc.first_hit(o, d, max_d);
  if (!hit) return {{"hit", false}};
  json id = nullptr;
  if (hit->building < city.buildings.size()) id = city.buildings[hit->building].id;
  return {{"hit", true},
          {"distance_m", number(hit->distance_m)},
          {"point", vec3(hit->point)},
          {"building", hit->building},
          {"building_id", id}};
}

/// The time-limit error of a slow request; `message` names the method and the limit.
[[noreturn]] void time_limit(std::string message) {
  throw RequestError{error_code::kTimeLimit, std::move(message)};
}

json shadow_volume_result(const shadow::Environment& env, const mapping::CityBundle& city,
                          const json& params, const RequestBudget& budget,
                          const std::string& limit_message) {
  check_keys(params, {"building", "building_id", "time", "max_length_m", "ground_z_m"});
  const bool by_index = params.contains("building"), by_id = params.contains("building_id");
  if (by_index == by_id) invalid("params: give exactly one of \"building\" (index) and \"building_id\"");
  std::uint32_t b = 0;
  if (by_index) {
    const json& j = params["building"];
    if (!j.is_number_integer() || j.get<long long>() < 0 ||
        j.get<long long>() >= static_cast<long long>(city.buildings.size()))
      invalid("params.building: expected a building index 0.." +
              std::to_string(city.buildings.size()) + " (exclusive)");
    b = static_cast<std::uint32_t>(j.get<long long>());
  } else {
    if (!params["building_id"].is_string()) invalid("params.building_id: expected a string");
    const auto& want = params["building_id"].get_ref<const std::string&>();
    std::size_t i = 0;
    while (i < city.buildings.size() && city.buildings[i].id != want) ++i;
    if (i == city.buildings.size()) invalid("params.building_id: no building '" + want + "'");
    b = static_cast<std::uint32_t>(i);
  }
  const shadow::UtcTime t = time_param(params);
  shadow::ShadowVolumeOptions o;
  o.max_length_m = optional_positive(params, "max_length_m", o.max_length_m);
  if (params.contains("ground_z_m")) o.ground_z_m = finite_number(params["ground_z_m"], "params.ground_z_m");
  // Polled by the construction between its exact Boolean steps (a complex building takes
  // seconds); a cancelled building comes back kCancelled.
  o.should_stop = [&budget] { return budget.expired(); };
  const shadow::SunPosition sun = env.sun(t);
  std::vector<std::string> ids(city.buildings.size());
  for (std::size_t i = 0; i < ids.size(); ++i) ids[i] = city.buildings[i].id;
  auto volumes = shadow::compute_shadow_volumes(city.mesh, sun, t, o, {b}, ids);
  if (volumes.size() != 1) throw RequestError{error_code::kInternalError, "shadow volume: no result"};
  const shadow::ShadowVolume& v = volumes.front();
  if (v.status == shadow::ShadowVolumeStatus::kCancelled || budget.expired()) time_limit(limit_message);
  const std::string who = "building " + std::to_string(b) + (v.building_id.empty() ? "" : " (" + v.building_id + ")");
  if (v.status == shadow::ShadowVolumeStatus::kSunBelowHorizon)
    unavailable("shadow_volume: " + who + ": the sun is below the horizon at " + shadow::format_iso8601(t));
  if (v.status == shadow::ShadowVolumeStatus::kFailed)
    unavailable("shadow_volume: " + who + ": " + (v.problem.empty() ? std::string("construction failed") : v.problem));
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
          {"sun_azimuth_deg", number(v.sun_azimuth_rad / kDeg)},
          {"sun_elevation_deg", number(v.sun_elevation_rad / kDeg)},
          {"sun_direction_enu", vec3(v.sun_direction_enu)},
          {"ground_z_m", number(v.ground_z_m)},
          {"sweep_length_m", number(v.sweep_length_m)},
          {"vertices", std::move(verts)},
          {"triangles", std::move(tris)}};
}

/// `plan`: params are a scenario file (docs/scenarios.md) without its world: the world is the
/// served environment, so "city", "bounds", "prisms", "sun" and "solar" are refused (clients
/// must not name files). The scenario reader does the validation.
json plan_result(const shadow::Environment& env, const CityServices& services, const Limits& limits,
                 const json& params, const RequestBudget& budget, const std::string& limit_message) {
  for (const char* k : {"city", "bounds", "prisms", "sun", "solar"})
    if (params.contains(k)) invalid(std::string("params.") + k + ": the world is the served one; not allowed in plan");
  json scenario = params;
  scenario["city"] = "(served)";  // marks a city scene; never opened (no load_world)
  const planning::MissionScenario sc = planning::parse_mission_scenario(scenario.dump(), "params", "/nonexistent");
  planning::ScenarioWorld world;
  world.env = std::shared_ptr<const shadow::Environment>(std::shared_ptr<void>(), &env);  // not owned
  if (services.bundle) world.origin = services.bundle->metadata.origin;
  planning::PlanRequest req = planning::make_request(sc, world);
  // The lattice is allocated before any time limit applies: bound its size first.
  const Eigen::Vector3d ext = env.bounds().sizes();
  const double zspan = std::max(0.0, std::min(req.vehicle.z_max_m, env.bounds().max().z()) -
                                         std::max(req.vehicle.z_min_m, env.bounds().min().z()));
  const double nodes = std::floor(ext.x() / req.resolution_m + 1) * std::floor(ext.y() / req.resolution_m + 1) *
                       std::floor(zspan / req.resolution_m + 1);
  if (!(nodes <= static_cast<double>(limits.max_plan_nodes)))
    invalid("params.planning.resolution_m: " + std::to_string(req.resolution_m) + " m gives about " +
            std::to_string(nodes) + " lattice nodes, more than the server's limit " +
            std::to_string(limits.max_plan_nodes));
  // The search stops at the smallest of the client's limit, --max-plan-time and what is left
  // of the request's time (the planners poll their wall clock). When the request's time is
  // what stopped it, the reply is the time-limit error, not a "time out" plan.
  const double remaining = budget.remaining_s();
  if (!(remaining > 0)) time_limit(limit_message);
  const double own = std::min(req.limits.max_planning_time_s, limits.max_plan_time_s);
  const bool budget_binds = remaining < own;
  req.limits.max_planning_time_s = std::min(own, remaining);
  const planning::PlanResult r = planning::plan(env, req);
  if (budget.expired() || (budget_binds && r.status == planning::PlanStatus::TimeOut))
    time_limit(limit_message);
  return json::parse(planning::summary_json(r, sc.name, req.departure));
}

}  // namespace

bool constant_time_equal(std::string_view a, std::string_view b) {
  // Every byte of the longer string is visited whatever the contents.
  const std::size_t n = a.size() > b.size() ? a.size() : b.size();
  volatile unsigned char diff = a.size() == b.size() ? 0 : 1;
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char x = i < a.size() ? static_cast<unsigned char>(a[i]) : 0;
    const unsigned char y = i < b.size() ? static_cast<unsigned char>(b[i]) : 0;
    diff = static_cast<unsigned char>(diff | (x ^ y));
  }
  return diff == 0;
}

Dispatcher::Dispatcher(const shadow::Environment& env, std::optional<BundleInfo> bundle,
                       Limits limits, std::string token, CityServices services)
    : env_(env), bundle_(std::move(bundle)), limits_(limits), token_(std::move(token)),
      services_(std::move(services)) {
  if (services_.bundle)
    raycaster_ = std::make_shared<const Raycaster>(
        std::shared_ptr<const mapping::CityMesh>(services_.bundle, &services_.bundle->mesh));
}

std::string Dispatcher::too_large_reply() const {
  return error_reply(nullptr, error_code::kLimitExceeded,
                     "request larger than " + std::to_string(limits_.max_request_bytes) +
                         " bytes; closing the connection");
}

std::string Dispatcher::too_many_connections_reply() {
  return error_reply(nullptr, error_code::kLimitExceeded, "too many connections");
}

bool is_slow_method(std::string_view method) { return method == "plan" || method == "shadow_volume"; }

double RequestBudget::remaining_s() const {
  if (deadline == std::chrono::steady_clock::time_point::max())
    return std::numeric_limits<double>::infinity();
  return std::chrono::duration<double>(deadline - std::chrono::steady_clock::now()).count();
}

RequestBudget RequestBudget::from_now(double limit_s, const std::atomic<bool>* cancelled) {
  RequestBudget b;
  b.cancelled = cancelled;
  // Beyond ~30 years the clock arithmetic could overflow; that is no limit anyway.
  if (limit_s < 1e9)
    b.deadline = std::chrono::steady_clock::now() +
                 std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                     std::chrono::duration<double>(std::max(limit_s, 0.0)));
  return b;
}

Dispatcher::Outcome Dispatcher::handle(std::string_view line, Session& session) const {
  Prepared p = prepare(line, session);
  if (!p.slow) return std::move(p.outcome);
  return run(*p.slow, RequestBudget::from_now(limits_.max_request_time_s));
}

Dispatcher::Outcome Dispatcher::handle_general(std::string_view line, Session& session) const {
  Prepared p = prepare_general(line, session);
  if (!p.slow) return std::move(p.outcome);
  return run(*p.slow, RequestBudget::from_now(limits_.max_request_time_s));
}

Dispatcher::Prepared Dispatcher::prepare(std::string_view line, Session& session) const {
  // The fast path accepts nesting depth 4 at most and never answers with an error.
  if (line.size() <= limits_.max_request_bytes && limits_.max_json_depth >= 4 &&
      (token_.empty() || session.authenticated)) {
    try {
      if (auto fast = detail::fast_reply(line, env_, limits_.max_batch_points))
        return {{std::move(*fast), false}, nullptr};
    } catch (...) {
      // bad_alloc and the like: the general path reports it
    }
  }
  return prepare_general(line, session);
}

std::string Dispatcher::time_limit_message(const std::string& method) const {
  char limit[32];
  std::snprintf(limit, sizeof limit, "%g", limits_.max_request_time_s);
  return method + ": not answered within the server's time limit of " + limit +
         " s per request (--request-time-limit); cancelled";
}

std::string Dispatcher::time_limit_reply(const SlowCall& call) const {
  return error_reply(call.id, error_code::kTimeLimit, time_limit_message(call.method));
}

std::string Dispatcher::busy_reply(const SlowCall& call) const {
  return error_reply(call.id, error_code::kBusy,
                     call.method + ": server busy: " + std::to_string(limits_.max_queued_jobs) +
                         " slow requests already wait for a worker; retry later");
}

const std::string& Dispatcher::method_of(const SlowCall& call) { return call.method; }

Dispatcher::Outcome Dispatcher::run(const SlowCall& call, const RequestBudget& budget) const {
  try {
    if (budget.expired()) return {time_limit_reply(call), false};
    Outcome out = compute(call, true, budget);
    // A reply later than the limit is never sent: the client has been told (or will be) that
    // the request timed out, whichever of the two the server delivers first.
    if (budget.expired()) return {time_limit_reply(call), false};
    return out;
  } catch (...) {
    return {error_reply(call.id, error_code::kInternalError, "internal error"), false};
  }
}

Dispatcher::Prepared Dispatcher::prepare_general(std::string_view line, Session& session) const {
  json id = nullptr;
  try {
    if (line.size() > limits_.max_request_bytes) return {{too_large_reply(), true}, nullptr};
    if (nesting_depth(line, limits_.max_json_depth) > limits_.max_json_depth)
      return {{error_reply(nullptr, error_code::kParseError,
                           "nested deeper than " + std::to_string(limits_.max_json_depth)),
               false},
              nullptr};
    json req = json::parse(line.begin(), line.end(), nullptr, /*allow_exceptions=*/false);
    const auto fail = [&](int code, const std::string& message, bool close = false) {
      return Prepared{{error_reply(id, code, message), close}, nullptr};
    };
    if (req.is_discarded()) return fail(error_code::kParseError, "parse error: not JSON");
    if (!req.is_object()) return fail(error_code::kInvalidRequest, "request must be a JSON object");
    if (req.contains("id")) {
      const json& i = req["id"];
      if (!(i.is_null() || i.is_string() || i.is_number()))
        return fail(error_code::kInvalidRequest, "id must be a string, a number or null");
      id = i;
    }
    for (const auto& [key, value] : req.items()) {
      if (key != "id" && key != "method" && key != "params" && key != "jsonrpc")
        return fail(error_code::kInvalidRequest, "unknown member \"" + key + "\"");
    }
    if (req.contains("jsonrpc") && req["jsonrpc"] != "2.0")
      return fail(error_code::kInvalidRequest, "jsonrpc must be \"2.0\" when given");
    if (!req.contains("method") || !req["method"].is_string())
      return fail(error_code::kInvalidRequest, "method: missing or not a string");
    auto call = std::make_shared<SlowCall>();
    call->method = req["method"].get<std::string>();
    call->params = json::object();
    if (req.contains("params")) {
      if (!req["params"].is_object()) return fail(error_code::kInvalidParams, "params must be an object");
      call->params = std::move(req["params"]);
    }
    const std::string& method = call->method;
    const json& params = call->params;

    if (!token_.empty() && !session.authenticated) {
      if (method != "hello")
        return fail(error_code::kUnauthorized, "unauthorized: send hello with the token first", true);
      const bool ok = params.contains("token") && params["token"].is_string() &&
                      constant_time_equal(params["token"].get_ref<const std::string&>(), token_);
      if (!ok) return fail(error_code::kUnauthorized, "unauthorized: wrong or missing token", true);
      session.authenticated = true;
    }
    call->id = id;
    // solar_power's batch form too: each pose costs a sun position and a shadow test,
    // 100,000 poses about 23 s on the Berlin tile (exact shadows).
    // clearance too while its distance map is still being built (up to ~30 s on Berlin at
    // start-up): answered on a worker, so it cannot hold an I/O thread that long.
    if (is_slow_method(method) || (method == "solar_power" && params.contains("poses")) ||
        (method == "clearance" && services_.clearance_ready && !services_.clearance_ready()))
      return {{}, std::move(call)};
    return {compute(*call, token_.empty() || session.authenticated, RequestBudget{}), nullptr};
  } catch (const std::bad_alloc&) {
    return {{error_reply(id, error_code::kInternalError, "out of memory"), false}, nullptr};
  } catch (const std::exception& e) {
    return {{error_reply(id, error_code::kInternalError, std::string("internal error: ") + e.what()), false},
            nullptr};
  } catch (...) {
    return {{error_reply(id, error_code::kInternalError, "internal error"), false}, nullptr};
  }
}

Dispatcher::Outcome Dispatcher::compute(const SlowCall& call, bool authenticated,
                                        const RequestBudget& budget) const {
  const json& id = call.id;
  const std::string& method = call.method;
  const json& params = call.params;
  try {
    json result;
    if (method == "hello") {
      check_keys(params, {"token", "protocol", "client"});
      if (params.contains("protocol") &&
          !(params["protocol"].is_number_integer() && params["protocol"].get<long long>() == kProtocolVersion))
        invalid("params.protocol: this server speaks protocol " + std::to_string(kProtocolVersion));
      result = {{"protocol", kProtocolVersion},
                {"server", "helio"},
                {"version", "0.1.0"},
                {"methods", kMethods},
                {"authenticated", authenticated},
                {"limits", limits_json(limits_)}};
    } else if (method == "info") {
      check_keys(params, {});
      json bundle = nullptr;
      if (bundle_) {
        bundle = {{"bundle_id", bundle_->bundle_id},
                  {"crs", bundle_->crs},
                  {"origin", {{"lat_deg", bundle_->origin_lat_deg},
                              {"lon_deg", bundle_->origin_lon_deg},
                              {"h_m", bundle_->origin_h_m}}},
                  {"resolution_m", bundle_->resolution_m},
                  {"atlas", bundle_->atlas.empty() ? json(nullptr) : json(bundle_->atlas)}};
      }
      result = {{"protocol", kProtocolVersion},
                {"server", "helio"},
                {"bounds", bounds_json(env_.bounds())},
                {"bundle", bundle},
                {"limits", limits_json(limits_)}};
    } else if (method == "sun") {
      check_keys(params, {"time"});
      const shadow::UtcTime t = time_param(params);
      const shadow::SunPosition s = env_.sun(t);
      result = {{"time_utc", shadow::format_iso8601(t)},
                {"azimuth_deg", number(s.azimuth_rad / kDeg)},
                {"zenith_deg", number(s.zenith_rad / kDeg)},
                {"apparent_zenith_deg", number(s.apparent_zenith_rad / kDeg)},
                {"elevation_deg", number(90.0 - s.zenith_rad / kDeg)},
                {"azimuth_rad", number(s.azimuth_rad)},
                {"zenith_rad", number(s.zenith_rad)},
                {"apparent_zenith_rad", number(s.apparent_zenith_rad)},
                {"direction_enu", vec3(s.direction_enu)},
                {"above_horizon", s.above_horizon()}};
    } else if (method == "occupied" || method == "clearance") {
      check_keys(params, {"point", "points"});
      std::vector<Eigen::Vector3d> pts;
      const bool batch = points_param(params, limits_.max_batch_points, pts);
      const bool occ = method == "occupied";
      json values = json::array();
      if (occ) {
        for (const bool b : sized(env_.occupied_batch(pts), pts.size())) values.push_back(b);
      } else {
        for (const double d : sized(env_.clearance_batch(pts), pts.size()))
          values.push_back(number(d));
      }
      result = {{occ ? "occupied" : "clearance_m", batch ? values : values[0]}};
    } else if (method == "occupancy") {
      check_keys(params, {"point", "points"});
      std::vector<Eigen::Vector3d> pts;
      const bool batch = points_param(params, limits_.max_batch_points, pts);
      json values = json::array();
      for (const shadow::Occupancy o : sized(env_.occupancy_batch(pts), pts.size()))
        values.push_back(shadow::to_string(o));
      result = {{"occupancy", batch ? values : values[0]}};
    } else if (method == "sunlit") {
      check_keys(params, {"point", "points", "time"});
      std::vector<Eigen::Vector3d> pts;
      const bool batch = points_param(params, limits_.max_batch_points, pts);
      const shadow::UtcTime t = time_param(params);
      if (batch) {
        json values = json::array();
        for (const bool b : sized(env_.sunlit_batch(pts, t), pts.size())) values.push_back(b);
        result = {{"sunlit", values}};
      } else {
        result = {{"sunlit", env_.sunlit(pts[0], t)}};
      }
    } else if (method == "solar_power") {
      check_keys(params, {"pose", "poses", "time"});
      const bool one = params.contains("pose"), many = params.contains("poses");
      if (one == many) invalid("params: give exactly one of \"pose\" and \"poses\"");
      const shadow::UtcTime t = time_param(params);
      if (one) {
        result = {{"power_w", number(env_.solar_power(pose_param(params["pose"], "params.pose"), t))}};
      } else {
        const json& arr = params["poses"];
        if (!arr.is_array()) invalid("params.poses: expected an array of poses");
        if (arr.size() > limits_.max_batch_points)
          invalid("params.poses: more than the limit " + std::to_string(limits_.max_batch_points));
        std::vector<shadow::Pose> poses;
        poses.reserve(arr.size());
        for (std::size_t i = 0; i < arr.size(); ++i)
          poses.push_back(pose_param(arr[i], "params.poses[" + std::to_string(i) + "]"));
        // In chunks, so that the time limit is checked between them.
        json values = json::array();
        for (std::size_t begin = 0; begin < poses.size(); begin += kPoseChunk) {
          if (budget.expired()) time_limit(time_limit_message(method));
          const std::size_t end = std::min(poses.size(), begin + kPoseChunk);
          const std::vector<shadow::Pose> chunk(poses.begin() + std::ptrdiff_t(begin),
                                                poses.begin() + std::ptrdiff_t(end));
          for (const double w : sized(env_.solar_power_batch(chunk, t), chunk.size()))
            values.push_back(number(w));
        }
        result = {{"power_w", values}};
      }
    } else if (method == "raycast") {
      if (!raycaster_) unavailable("raycast: the server has no city mesh");
      result = raycast_result(*raycaster_, *services_.bundle, params);
    } else if (method == "shadow_volume") {
      if (!services_.bundle) unavailable("shadow_volume: the server has no city mesh");
      result = shadow_volume_result(env_, *services_.bundle, params, budget, time_limit_message(method));
    } else if (method == "plan") {
      result = plan_result(env_, services_, limits_, params, budget, time_limit_message(method));
    } else {
      return {error_reply(id, error_code::kMethodNotFound, "method not found: " + method), false};
    }
    return {dump(json{{"jsonrpc", "2.0"}, {"id", id}, {"result", std::move(result)}}), false};
  } catch (const RequestError& e) {
    return {error_reply(id, e.code, e.message), false};
  } catch (const helio::Error& e) {
    // The environment refused the input (a time ERFA cannot handle, a point out of range).
    return {error_reply(id, error_code::kInvalidParams, e.what()), false};
  } catch (const std::bad_alloc&) {
    return {error_reply(id, error_code::kInternalError, "out of memory"), false};
  } catch (const std::exception& e) {
    return {error_reply(id, error_code::kInternalError, std::string("internal error: ") + e.what()), false};
  } catch (...) {
    return {error_reply(id, error_code::kInternalError, "internal error"), false};
  }
}

}  // namespace helio::server
