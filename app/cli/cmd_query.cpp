// `helio query`: one protocol request, against a bundle in-process or a running server.
#include "command_registry.hpp"

#include "helio/app/city_environment.hpp"
#include "helio/app/world.hpp"
#include "helio/mapping/city.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/mapping/json_reader.hpp"
#include "helio/server/client.hpp"
#include "helio/server/methods.hpp"
#include "helio/server/protocol.hpp"
#include "helio/shadow/city_atlas.hpp"
#include "helio/shadow/exact_shadow.hpp"
#include "helio/shadow/sun.hpp"
#include "helio/shadow/time.hpp"

#include <nlohmann/json.hpp>

#include <fstream>
#include <iostream>
#include <limits>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

namespace {

using nlohmann::json;

struct QueryOptions {
  std::vector<std::string> args;  // [BUNDLE] METHOD ARGS...
  std::string atlas;
  std::string connect;
  std::string token_file;
  std::string time;
  std::string frame;
  std::size_t max_open_tiles = helio::app::CityEnvironmentOptions{}.max_open_tiles;
  bool exact = false;
  bool json = false;
};

double number_arg(const std::string& s) {
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(s, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != s.size() || s.empty()) throw helio::RangeError("query: '" + s + "' is not a number");
  return v;
}

/// The protocol's methods (the server's method table), joined by `sep`.
std::string method_list(const char* sep) {
  std::string out;
  for (const auto& m : helio::server::method_table())
    out += (out.empty() ? "" : sep) + std::string(m.name);
  return out;
}

/// `helio query`'s METHOD ARGS usage, from the method table.
std::string methods_usage() {
  std::string out;
  for (const auto& m : helio::server::method_table())
    out += (out.empty() ? "" : "; ") + std::string(m.name) +
           (m.query_usage.empty() ? "" : " " + std::string(m.query_usage));
  return out;
}

json build_params(const std::string& method, const std::vector<std::string>& a,
                  const std::string& time) {
  json p = json::object();
  auto need_time = [&] {
    if (time.empty()) throw helio::RangeError("query " + method + ": --time is required");
    p["time"] = time;
  };
  if (method == "hello" || method == "info") {
    if (!a.empty()) throw helio::RangeError("query " + method + ": takes no arguments");
  } else if (method == "sun") {
    if (!a.empty()) throw helio::RangeError("query sun: takes no arguments (use --time)");
    need_time();
  } else if (method == "occupied" || method == "occupancy" || method == "clearance" ||
             method == "sunlit") {
    if (a.empty() || a.size() % 3 != 0)
      throw helio::RangeError("query " + method + ": give X Y Z (metres), or several triples");
    json pts = json::array();
    for (std::size_t i = 0; i < a.size(); i += 3)
      pts.push_back({number_arg(a[i]), number_arg(a[i + 1]), number_arg(a[i + 2])});
    if (pts.size() == 1)
      p["point"] = pts[0];
    else
      p["points"] = pts;
    if (method == "sunlit") need_time();
  } else if (method == "solar_power") {
    if (a.size() < 3 || a.size() > 6)
      throw helio::RangeError("query solar_power: give X Y Z [HEADING_DEG [BANK_DEG [PITCH_DEG]]]");
    json pose = {{"position", {number_arg(a[0]), number_arg(a[1]), number_arg(a[2])}}};
    const char* names[] = {"heading_deg", "bank_deg", "pitch_deg"};
    for (std::size_t i = 3; i < a.size(); ++i) pose[names[i - 3]] = number_arg(a[i]);
    p["pose"] = pose;
    need_time();
  } else if (method == "raycast") {
    if (a.size() != 6 && a.size() != 7)
      throw helio::RangeError("query raycast: give X Y Z DX DY DZ [MAX_DISTANCE] (metres)");
    p["origin"] = {number_arg(a[0]), number_arg(a[1]), number_arg(a[2])};
    p["direction"] = {number_arg(a[3]), number_arg(a[4]), number_arg(a[5])};
    if (a.size() == 7) p["max_distance_m"] = number_arg(a[6]);
  } else if (method == "shadow_volume") {
    if (a.size() != 1) throw helio::RangeError("query shadow_volume: give BUILDING (index or id)");
    const std::string& b = a[0];
    if (!b.empty() && b.find_first_not_of("0123456789") == std::string::npos)
      p["building"] = std::stoll(b);
    else
      p["building_id"] = b;
    need_time();
  } else if (method == "plan") {
    if (a.size() != 1)
      throw helio::RangeError(
          "query plan: give REQUEST.json (a scenario's vehicle, planning, "
          "mission and privacy; the world is the server's)");
    p = helio::read_json_file(a[0]);
    if (!p.is_object()) throw helio::InputError(a[0] + ": expected a JSON object");
  } else {
    throw helio::RangeError("query: unknown method '" + method + "' (" + method_list(", ") + ")");
  }
  return p;
}

void print_plain(const json& j, const std::string& prefix) {
  if (j.is_object()) {
    for (const auto& [k, v] : j.items()) print_plain(v, prefix.empty() ? k : prefix + "." + k);
  } else if (j.is_array() && !j.empty() && (j[0].is_array() || j[0].is_object() || j.size() > 3)) {
    for (std::size_t i = 0; i < j.size(); ++i)
      print_plain(j[i], prefix + "[" + std::to_string(i) + "]");
  } else {
    std::cout << prefix << ": " << (j.is_string() ? j.get<std::string>() : j.dump()) << "\n";
  }
}

/// One request through an in-process Dispatcher; the reply's result (errors thrown).
json dispatch(const helio::shadow::Environment& env, const helio::server::BundleInfo& info,
              const helio::server::CityServices& services, const std::string& method,
              const json& params) {
  using namespace helio::server;
  // In-process, one request and nobody else to serve: no per-request time limit.
  Limits limits;
  limits.max_request_time_s = std::numeric_limits<double>::infinity();
  const Dispatcher dispatcher(env, info, limits, {}, services);
  Dispatcher::Session session;
  const json request = {{"id", 1}, {"method", method}, {"params", params}};
  const json reply = json::parse(dispatcher.handle(request.dump(), session).reply);
  if (reply.contains("error")) {
    const std::string message = reply["error"]["message"].get<std::string>();
    throw RemoteError(reply["error"]["code"].get<int>(),
                      message.rfind(method + ":", 0) == 0 ? message : method + ": " + message);
  }
  return reply["result"];
}

/// `sunlit --exact` on a city: per point, the sun from ERFA at the owning tile's origin (not
/// an atlas slot) and ExactShadow over the meshes that can shade that tile then
/// (shadow::gather_halo_mesh, the atlas's own halo), at the point in the tile's frame. Points in
/// no tile are not sunlit.
json exact_city_sunlit(const helio::app::CityEnvironment& city, const json& params) {
  namespace sh = helio::shadow;
  const sh::UtcTime t = sh::parse_iso8601(params.at("time").get<std::string>());
  const bool one = params.contains("point");
  const json pts = one ? json::array({params["point"]}) : params.at("points");
  const bool wgs84 = params.value("frame", "crs") == "wgs84";
  json out = json::array();
  for (const json& p : pts) {
    Eigen::Vector3d x(p.at(0).get<double>(), p.at(1).get<double>(), p.at(2).get<double>());
    if (wgs84) x = city.from_wgs84(x);
    const auto tile = city.tile_at(x.x(), x.y());
    if (!tile) {
      out.push_back(false);
      continue;
    }
    const auto& info = city.manifest().tiles[*tile];
    const sh::SunPosition sun =
        sh::sun_position(info.origin.lat_deg, info.origin.lon_deg, info.origin.h_m, t);
    if (!sun.above_horizon()) {
      out.push_back(false);
      continue;
    }
    const auto mesh = sh::gather_halo_mesh(city.city_dir(), city.manifest(), info.id,
                                           sun.direction_enu, sh::TileAtlasOptions{}.halo_cap_m);
    const sh::ExactShadow exact(mesh);
    out.push_back(exact.sunlit(city.to_tile_frame(*tile, x), sun.direction_enu));
  }
  return json{{"sunlit", one ? out[0] : out}};
}

/// `helio query CITY ...` in-process.
json query_city(const QueryOptions& o, const std::string& dir, const std::string& method,
                const json& params) {
  helio::app::CityEnvironmentOptions co;
  co.max_open_tiles = o.max_open_tiles;
  const helio::app::CityEnvironment city(dir, o.atlas, co);
  if (o.exact) {
    if (method != "sunlit") throw helio::RangeError("query --exact: only for sunlit");
    return exact_city_sunlit(city, params);
  }
  helio::server::CityServices services;
  services.from_wgs84 = [&city](const Eigen::Vector3d& g) { return city.from_wgs84(g); };
  return dispatch(city, city.info(), services, method, params);
}

int run_query(const QueryOptions& o) {
  using namespace helio::server;
  std::vector<std::string> a = o.args;
  std::string bundle;
  if (o.connect.empty()) {
    if (a.size() < 2)
      throw helio::RangeError("query: give BUNDLE METHOD ARGS... or --connect ADDR METHOD ARGS...");
    bundle = a.front();
    a.erase(a.begin());
  } else if (a.empty()) {
    throw helio::RangeError("query: give METHOD ARGS...");
  }
  const std::string method = a.front();
  a.erase(a.begin());
  json params = build_params(method, a, o.time);
  if (!o.frame.empty()) params["frame"] = o.frame;

  json result;
  if (!o.connect.empty()) {
    std::string token;
    if (!o.token_file.empty()) {
      std::ifstream in(o.token_file, std::ios::binary);
      if (!in) throw helio::InputError(o.token_file + ": cannot read the token file");
      std::getline(in, token);
      while (!token.empty() && (token.back() == '\r' || token.back() == ' ')) token.pop_back();
    }
    RemoteEnvironment remote(o.connect, token);
    result = method == "hello" ? remote.server_hello() : remote.call(method, params);
  } else {
    if (helio::mapping::is_city(bundle)) {
      result = query_city(o, bundle, method, params);
    } else {
      helio::app::WorldSource source;
      source.bundle = bundle;
      source.atlas = o.atlas;
      if (o.exact) source.shadow_mode = helio::shadow::ShadowMode::exact;
      const helio::app::World world = helio::app::open_world(source);
      result = dispatch(*world.env, world.info, world.services(), method, params);
    }
  }
  if (o.json)
    std::cout << result.dump() << "\n";
  else
    print_plain(result, "");
  return 0;
}

const helio::cli::RegisterCommand kRegisterQuery{[](CLI::App& app) -> std::function<int()> {
  auto o = std::make_shared<QueryOptions>();
  auto* sub = app.add_subcommand(
      "query",
      "One environment query, in-process over a bundle or a city or against a running "
      "server: helio query (BUNDLE | CITY | --connect ADDR) METHOD ARGS...");
  sub->add_option("args", o->args,
                  "[BUNDLE] METHOD ARGS...: " + methods_usage() + "; local ENU metres, degrees")
      ->required();
  sub->add_option("--atlas", o->atlas,
                  "Shadow atlas of the bundle, or the ATLASDIR of a city (in-process mode)");
  sub->add_option("--frame", o->frame,
                  "Positions given as \"crs\" (a city's easting, northing, height; a bundle's "
                  "local metres; the default) or \"wgs84\" (latitude, longitude, ellipsoidal "
                  "height)")
      ->check(CLI::IsMember({"crs", "wgs84"}));
  sub->add_option("--max-open-tiles", o->max_open_tiles, "A city: most tiles open at once")
      ->check(CLI::PositiveNumber);
  sub->add_flag("--exact", o->exact,
                "sunlit at the true sun position with exact ray tests (a city: over the "
                "buildings of every tile that can shade the point's tile)");
  sub->add_option("--connect", o->connect, "Server address HOST:PORT or unix:PATH");
  sub->add_option("--token-file", o->token_file, "File with the server's token (--connect)");
  sub->add_option("--time", o->time,
                  "UTC instant, ISO 8601 with an offset (sun, sunlit, solar_power)");
  sub->add_flag("--json", o->json, "Print the result as one JSON object");
  return [o]() { return run_query(*o); };
}};

}  // namespace
