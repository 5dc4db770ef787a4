// Request parsing, authentication and dispatch of the wire protocol (docs/protocol.md). The
// methods themselves, their parameters and handlers are the table of method_table.cpp.
#include "helio/server/protocol.hpp"

#include "helio/server/fast_path.hpp"

#include "method_table.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/server/raycast.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <limits>
#include <new>
#include <string>
#include <utility>

namespace helio::server {

/// A parsed, validated request, kept until a worker runs it (or answered at once).
struct SlowCall {
  nlohmann::json id;
  std::string method;
  const MethodSpec* spec = nullptr;
  detail::Args args;
};

namespace {

using detail::RequestError;
using nlohmann::json;

constexpr double kMaxLatitudeDeg = 90.0;
constexpr double kMaxLongitudeDeg = 180.0;

/// Deepest nesting of arrays/objects in `text`, outside strings. nlohmann's parser recurses,
/// so a line of a million '[' must be refused before it is parsed.
std::size_t nesting_depth(std::string_view text, std::size_t limit) {
  std::size_t depth = 0, deepest = 0;
  bool in_string = false, escaped = false;
  for (const char c : text) {
    if (in_string) {
      if (escaped)
        escaped = false;
      else if (c == '\\')
        escaped = true;
      else if (c == '"')
        in_string = false;
      continue;
    }
    if (c == '"')
      in_string = true;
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
  return dump(
      json{{"jsonrpc", "2.0"}, {"id", id}, {"error", {{"code", code}, {"message", message}}}});
}

/// The envelope of a request: id, method and params.
struct Envelope {
  json id = nullptr;
  std::string method;
  json params = json::object();
};

/// Reads the envelope of `line` into `e` (the id as soon as it is known, for the error
/// reply). Throws RequestError for anything that is not a well-formed request.
void parse_envelope(std::string_view line, const Limits& limits, Envelope& e) {
  if (nesting_depth(line, limits.max_json_depth) > limits.max_json_depth)
    throw RequestError{error_code::kParseError,
                       "nested deeper than " + std::to_string(limits.max_json_depth)};
  json req = json::parse(line.begin(), line.end(), nullptr, /*allow_exceptions=*/false);
  if (req.is_discarded()) throw RequestError{error_code::kParseError, "parse error: not JSON"};
  if (!req.is_object())
    throw RequestError{error_code::kInvalidRequest, "request must be a JSON object"};
  if (req.contains("id")) {
    const json& i = req["id"];
    if (!(i.is_null() || i.is_string() || i.is_number()))
      throw RequestError{error_code::kInvalidRequest, "id must be a string, a number or null"};
    e.id = i;
  }
  for (const auto& [key, value] : req.items())
    if (key != "id" && key != "method" && key != "params" && key != "jsonrpc")
      throw RequestError{error_code::kInvalidRequest, "unknown member \"" + key + "\""};
  if (req.contains("jsonrpc") && req["jsonrpc"] != "2.0")
    throw RequestError{error_code::kInvalidRequest, "jsonrpc must be \"2.0\" when given"};
  if (!req.contains("method") || !req["method"].is_string())
    throw RequestError{error_code::kInvalidRequest, "method: missing or not a string"};
  e.method = req["method"].get<std::string>();
  if (req.contains("params")) {
    if (!req["params"].is_object())
      throw RequestError{error_code::kInvalidParams, "params must be an object"};
    e.params = std::move(req["params"]);
  }
}

/// One position [lat_deg, lon_deg, h_m] of a "wgs84" request, replaced by the environment's
/// coordinates of it.
void convert_wgs84(json& p, const std::string& where, const CityServices& services) {
  const bool shape = p.is_array() && p.size() == 3 &&
                     std::all_of(p.begin(), p.end(), [](const json& x) { return x.is_number(); });
  if (!shape) detail::invalid(where + ": expected [lat_deg, lon_deg, h_m] (frame wgs84)");
  const Eigen::Vector3d g(p[0].get<double>(), p[1].get<double>(), p[2].get<double>());
  if (!g.allFinite() || std::abs(g.x()) > kMaxLatitudeDeg || std::abs(g.y()) > kMaxLongitudeDeg)
    detail::invalid(where + ": latitude must be within +-90 and longitude within +-180 degrees");
  const Eigen::Vector3d c = services.from_wgs84(g);
  p = json::array({c.x(), c.y(), c.z()});
}

/// The request's "frame" (docs/protocol.md): absent or "crs": positions are the environment's
/// own coordinates (a city's CRS, a bundle's local frame); "wgs84": every position parameter
/// of `method` is [lat_deg, lon_deg, h_m] and is converted before validation. The key is
/// removed, so the validators see positions only.
void apply_frame(const MethodSpec& method, json& params, const CityServices& services) {
  const auto f = params.find("frame");
  if (f == params.end()) return;
  if (!f->is_string() || (*f != "crs" && *f != "wgs84"))
    detail::invalid("params.frame: expected \"crs\" or \"wgs84\"");
  const bool wgs84 = *f == "wgs84";
  params.erase(f);
  if (!wgs84) return;
  if (!services.from_wgs84)
    detail::invalid("params.frame: this server has no WGS84 conversion (no georeferenced map)");
  for (const ParamSpec& spec : method.params) {
    const auto v = params.find(std::string(spec.key));
    if (v == params.end()) continue;
    const std::string where = "params." + std::string(spec.key);
    auto each = [&](auto&& fn) {
      if (!v->is_array()) detail::invalid(where + ": expected an array");
      for (std::size_t i = 0; i < v->size(); ++i)
        fn((*v)[i], where + "[" + std::to_string(i) + "]");
    };
    auto position = [&](json& pose, const std::string& w) {
      if (!pose.is_object() || !pose.contains("position"))
        detail::invalid(w + ".position: missing");
      convert_wgs84(pose["position"], w + ".position", services);
    };
    if (spec.kind == ParamKind::point)
      convert_wgs84(*v, where, services);
    else if (spec.kind == ParamKind::points)
      each([&](json& p, const std::string& w) { convert_wgs84(p, w, services); });
    else if (spec.kind == ParamKind::pose)
      position(*v, where);
    else if (spec.kind == ParamKind::poses)
      each(position);
  }
}

/// The reply of an exception thrown while answering a request (never rethrows).
std::string reply_of_current_exception(const json& id) {
  try {
    throw;
  } catch (const RequestError& e) {
    return error_reply(id, e.code, e.message);
  } catch (const helio::Error& e) {
    // A reader below refused the input (a time ERFA cannot handle, a scenario field).
    return error_reply(id, error_code::kInvalidParams, e.what());
  } catch (const std::bad_alloc&) {
    return error_reply(id, error_code::kInternalError, "out of memory");
  } catch (const std::exception& e) {
    return error_reply(id, error_code::kInternalError, std::string("internal error: ") + e.what());
  } catch (...) {
    return error_reply(id, error_code::kInternalError, "internal error");
  }
}

}  // namespace

std::vector<std::string_view> method_names() {
  std::vector<std::string_view> names;
  for (const MethodSpec& m : method_table()) names.push_back(m.name);
  return names;
}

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
    : env_(env),
      bundle_(std::move(bundle)),
      limits_(limits),
      token_(std::move(token)),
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
  Envelope e;
  try {
    if (line.size() > limits_.max_request_bytes) return {{too_large_reply(), true}, nullptr};
    parse_envelope(line, limits_, e);
    if (!token_.empty() && !session.authenticated) {
      if (e.method != "hello")
        return {{error_reply(e.id, error_code::kUnauthorized,
                             "unauthorized: send hello with the token first"),
                 true},
                nullptr};
      const auto token = e.params.find("token");
      if (token == e.params.end() || !token->is_string() ||
          !constant_time_equal(token->get_ref<const std::string&>(), token_))
        return {
            {error_reply(e.id, error_code::kUnauthorized, "unauthorized: wrong or missing token"),
             true},
            nullptr};
      session.authenticated = true;
    }
    const MethodSpec* spec = find_method(e.method);
    if (!spec)
      return {
          {error_reply(e.id, error_code::kMethodNotFound, "method not found: " + e.method), false},
          nullptr};
    auto call = std::make_shared<SlowCall>();
    call->id = e.id;
    call->method = e.method;
    call->spec = spec;
    apply_frame(*spec, e.params, services_);
    call->args = detail::validate_params(*spec, e.params, limits_);
    if (detail::runs_on_worker(*spec, call->args, services_)) return {{}, std::move(call)};
    return {compute(*call, token_.empty() || session.authenticated, RequestBudget{}), nullptr};
  } catch (...) {
    return {{reply_of_current_exception(e.id), false}, nullptr};
  }
}

Dispatcher::Outcome Dispatcher::compute(const SlowCall& call, bool authenticated,
                                        const RequestBudget& budget) const {
  try {
    detail::CallContext c{env_,      limits_,          bundle_,
                          services_, raycaster_.get(), authenticated,
                          budget,    call.args,        time_limit_message(call.method),
                          nullptr};
    call.spec->handler(c);
    return {dump(json{{"jsonrpc", "2.0"}, {"id", call.id}, {"result", std::move(c.result)}}),
            false};
  } catch (...) {
    return {reply_of_current_exception(call.id), false};
  }
}

}  // namespace helio::server
