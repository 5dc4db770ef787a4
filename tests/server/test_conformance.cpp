// Protocol conformance, in the spirit of OMPL's planner tests: every method of the method
// table (methods.hpp) goes through the same checks, so a new method is covered as soon as it
// is in the table (and the suite fails until its kinds and expected failures are listed here):
//  - a valid request of each method is answered with a result;
//  - each malformed parameter of each kind (missing, wrong type, NaN, huge, out of range,
//    unknown key) gives the documented error code, never an internal error, and the server
//    answers the next request on the same connection;
//  - each expected failure of each method gives its documented status value or error code;
//  - every one of these replies is the same in-process (Dispatcher::handle) and over a real
//    socket (TCP and Unix).
// The expectations are the protocol's documentation (docs/protocol.md), written out here.
#include "box_env.hpp"
#include "city_fixture.hpp"
#include "line_client.hpp"
#include "requests.hpp"
#include "running_server.hpp"

#include "helio/planning/plan.hpp"
#include "helio/server/methods.hpp"
#include "helio/server/protocol.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace helio::server {
namespace {

using nlohmann::json;
using namespace test;  // BoxEnv, LineClient, RunningServer, kNoon, kNight, req, ...
namespace ec = error_code;
constexpr std::size_t kBatchLimit = 4;  // the servers' max_batch_points here

/// A malformed value of a kind: its JSON text (raw, so that NaN can be sent) and the code
/// the protocol documents for it.
struct Bad {
  std::string text;
  int code;
  std::string what;
};

/// A valid value of each kind, and per parameter key where the kind alone does not say.
json valid_value(const ParamSpec& p) {
  static const std::map<std::string, json> by_key = {
      {"building_id", "box"},
      {"protocol", kProtocolVersion},
      {"vehicle", {{"z_min_m", 20}, {"z_max_m", 40}, {"speed_mps", 12}}},
      {"planning", {{"planner", "astar"}, {"resolution_m", 10}}},
      {"mission", {{"start", {-45, -45, 20}}, {"goal", {45, -45, 20}}, {"departure", kNoon}}}};
  if (const auto it = by_key.find(std::string(p.key)); it != by_key.end()) return it->second;
  switch (p.kind) {
    case ParamKind::point:
      return {0, 0, 45};
    case ParamKind::points:
      return {{0, 0, 45}, {15, 15, 10}};
    case ParamKind::direction:
      return {0, 0, -1};
    case ParamKind::time:
      return kNoon;
    case ParamKind::pose:
      return {{"position", {0, 0, 45}}, {"heading_deg", 10}};
    case ParamKind::poses:
      return json::array({{{"position", {0, 0, 45}}}});
    case ParamKind::positive:
      return 5.0;
    case ParamKind::finite:
      return 0.0;
    case ParamKind::index:
      return 0;
    case ParamKind::integer:
      return 1;
    case ParamKind::string:
      return "conformance";
    case ParamKind::object:
      return json::object();
  }
  return nullptr;
}

/// The malformed values of each kind (docs/protocol.md, "Errors" and "Values"). A kind
/// without an entry fails the suite: a new kind needs its malformed values listed here.
std::optional<std::vector<Bad>> bad_values(ParamKind kind) {
  const int P = ec::kInvalidParams, parse = ec::kParseError;
  switch (kind) {
    case ParamKind::point:
    case ParamKind::direction: {
      std::vector<Bad> v{{"\"x\"", P, "wrong type"},     {"[1,2]", P, "two numbers"},
                         {"[1,\"2\",3]", P, "a string"}, {"[NaN,0,0]", parse, "NaN"},
                         {"[1e999,0,0]", parse, "huge"}, {"[0,-1e999,0]", parse, "huge negative"}};
      if (kind == ParamKind::direction) v.push_back({"[0,0,0]", P, "zero"});
      return v;
    }
    case ParamKind::points:
      return std::vector<Bad>{
          {"[0,0,0]", P, "numbers, not points"},
          {"{}", P, "wrong type"},
          {"[[0,0,NaN]]", parse, "NaN"},
          {"[[0,0,1e999]]", parse, "huge"},
          {"[[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0]]", P, "over the batch limit"}};
    case ParamKind::time:
      return std::vector<Bad>{{"true", P, "wrong type"},
                              {"\"2024-06-21T11:00:00\"", P, "no offset"},
                              {"\"noon\"", P, "not a time"},
                              {"NaN", parse, "NaN"},
                              {"1e999", parse, "huge"},
                              {"1e300", P, "past the year 9999"},
                              {"253402300800", P, "the first second of the year 10000"},
                              {"-62135596801", P, "the last second before the year 1"},
                              {"\"10000-01-01T00:00:00Z\"", P, "year 10000"}};
    case ParamKind::pose:
      return std::vector<Bad>{
          {"[0,0,0]", P, "wrong type"},
          {"{}", P, "no position"},
          {"{\"position\":[0,0,NaN]}", parse, "NaN"},
          {"{\"position\":[0,0,45],\"heading_deg\":1e999}", parse, "huge angle"},
          {"{\"position\":[0,0,45],\"heading_deg\":1,\"heading_rad\":1}", P, "two units"},
          {"{\"position\":[0,0,45],\"roll_deg\":1}", P, "unknown field"}};
    case ParamKind::poses:
      return std::vector<Bad>{
          {"{}", P, "wrong type"},
          {"[{\"position\":[NaN,0,0]}]", parse, "NaN"},
          {"[{\"position\":[1e999,0,0]}]", parse, "huge"},
          {"[{\"position\":[0,0,1]},{\"position\":[0,0,1]},{\"position\":[0,0,1]},"
           "{\"position\":[0,0,1]},{\"position\":[0,0,1]}]",
           P, "over the batch limit"}};
    case ParamKind::positive:
      return std::vector<Bad>{{"\"5\"", P, "wrong type"},
                              {"NaN", parse, "NaN"},
                              {"1e999", parse, "huge"},
                              {"0", P, "zero"},
                              {"-1", P, "negative"}};
    case ParamKind::finite:
      return std::vector<Bad>{
          {"\"0\"", P, "wrong type"}, {"NaN", parse, "NaN"}, {"1e999", parse, "huge"}};
    case ParamKind::index:
      return std::vector<Bad>{{"\"0\"", P, "wrong type"},
                              {"0.5", P, "not an integer"},
                              {"-1", P, "negative"},
                              {"NaN", parse, "NaN"},
                              {"1e999", parse, "huge"},
                              {"1e300", P, "huge finite, not an integer"},
                              {"99999999999999999999999", P, "beyond 64 bits"}};
    case ParamKind::integer:
      return std::vector<Bad>{{"\"1\"", P, "wrong type"},
                              {"1.5", P, "not an integer"},
                              {"NaN", parse, "NaN"},
                              {"99999999999999999999999", P, "beyond 64 bits"}};
    case ParamKind::string:
      return std::vector<Bad>{{"7", P, "wrong type"}, {"null", P, "null"}};
    case ParamKind::object:
      return std::vector<Bad>{{"7", P, "wrong type"}, {"[]", P, "an array"}};
  }
  return std::nullopt;
}

/// The valid params of a method: every required parameter and the first of the one_of ones.
json valid_params(const MethodSpec& m) {
  json p = json::object();
  bool one_of_done = false;
  for (const ParamSpec& s : m.params) {
    if (s.need == ParamNeed::required || (s.need == ParamNeed::one_of && !one_of_done))
      p[std::string(s.key)] = valid_value(s);
    if (s.need == ParamNeed::one_of) one_of_done = true;
  }
  return p;
}

/// A request line with `params`, where the string "@BAD@" is replaced by raw text.
std::string line(int id, const MethodSpec& m, const json& params, const std::string& raw = {}) {
  std::string text = json{{"id", id}, {"method", std::string(m.name)}, {"params", params}}.dump();
  const auto at = text.find("\"@BAD@\"");
  if (at != std::string::npos) text.replace(at, 7, raw);
  return text;
}

/// What an expected failure must give: an error code, or a member of the result and its value.
struct Expected {
  json params;
  std::optional<int> code;
  std::string member;
  json value;
  bool without_city = false;  ///< Asked of a server without a city mesh.
};

json plan_with(json mission_changes, json planning = {{"planner", "astar"}, {"resolution_m", 10}},
               json vehicle = {{"z_min_m", 20}, {"z_max_m", 40}, {"speed_mps", 12}}) {
  json mission = {{"start", {-45, -45, 20}}, {"goal", {45, -45, 20}}, {"departure", kNoon}};
  if (mission_changes.is_object()) mission.update(mission_changes);
  return {{"vehicle", vehicle}, {"planning", planning}, {"mission", mission}};
}

/// Each method's expected failures with their documented outcome (docs/protocol.md).
std::map<std::string, std::vector<Expected>> expected_failures() {
  std::map<std::string, std::vector<Expected>> e;
  e["hello"] = {{{{"protocol", 2}}, ec::kInvalidParams, {}, {}}};
  e["info"] = {};  // info has no expected failure: it always answers
  e["sun"] = {{{{"time", kNight}}, {}, "above_horizon", false}};
  e["occupied"] = {{{{"point", {0, 0, 100}}}, {}, "occupied", true},  // outside the map
                   {{{"point", {15, 15, 10}}}, {}, "occupied", true}};
  e["occupancy"] = {{{{"point", {0, 0, 100}}}, {}, "occupancy", "unknown"},  // outside the map
                    {{{"point", {15, 15, 10}}}, {}, "occupancy", "occupied"}};
  e["clearance"] = {{{{"point", {15, 15, 10}}}, {}, "clearance_m", 0.0}};
  e["sunlit"] = {{{{"point", {0, 0, 45}}, {"time", kNight}}, {}, "sunlit", false}};
  e["solar_power"] = {
      {{{"pose", {{"position", {0, 0, 45}}}}, {"time", kNight}}, {}, "power_w", 0.0}};
  e["raycast"] = {
      {{{"origin", {0, 0, 45}}, {"direction", {0, 0, 1}}}, {}, "hit", false},
      {{{"origin", {0, 0, 45}}, {"direction", {0, 0, -1}}}, ec::kUnavailable, {}, {}, true}};
  e["shadow_volume"] = {{{{"building", 0}, {"time", kNight}}, ec::kUnavailable, {}, {}},
                        {{{"building", 1}, {"time", kNoon}}, ec::kInvalidParams, {}, {}},
                        {{{"building_id", "nope"}, {"time", kNoon}}, ec::kInvalidParams, {}, {}},
                        {{{"building", 0}, {"time", kNoon}}, ec::kUnavailable, {}, {}, true}};
  e["plan"] = {
      {plan_with({{"start", {15, 15, 20}}}), {}, "status", "start_occupied"},  // inside the box
      {plan_with({{"goal", {15, 15, 20}}}), {}, "status", "goal_occupied"},
      {plan_with({{"start", {-45, -45, 50}}}), {}, "status", "start_occupied"},  // above the band
      {plan_with({{"goal", {0, 0, 1000}}}), {}, "status", "goal_occupied"},      // outside the map
      {plan_with({}, {{"planner", "astar"}, {"resolution_m", 10}, {"max_expansions", 1}}),
       {},
       "status",
       "time_out"},
      {plan_with(
           {}, {{"planner", "energy_optimal"}, {"resolution_m", 10}},
           {{"z_min_m", 20}, {"z_max_m", 40}, {"battery_capacity_j", 100}, {"battery_min_j", 90}}),
       {},
       "status",
       "infeasible_energy"},
      {plan_with({}, {{"planner", "astar"}, {"resolution_m", 0.05}}),
       ec::kInvalidParams,
       {},
       {}},  // node limit
      {plan_with({}, {{"planner", "teleport"}, {"resolution_m", 10}}), ec::kInvalidParams, {}, {}},
      {plan_with({{"start", {{"lat_deg", 52}, {"lon_deg", 13.4}, {"h_m", 60}}}}),
       ec::kInvalidParams,
       {},
       {},
       true}};  // geographic without a georeference
  return e;
}

/// The in-process dispatcher and the socket server over the same environment and limits.
struct Fixture {
  explicit Fixture(bool with_city)
      : services(with_city ? CityServices{test::box_city()} : CityServices{}),
        dispatcher(env, std::nullopt, options().limits, {}, services),
        server(env, options(), services),
        tcp(server.port, 30.0),
        unix_client(server.socket, 30.0) {}
  static ServerOptions options() {
    ServerOptions o;
    o.limits.max_batch_points = kBatchLimit;
    return o;
  }
  /// The reply in-process, after checking that both sockets give the same one.
  json ask(const std::string& request) {
    Dispatcher::Session session;
    const json local = json::parse(dispatcher.handle(request, session).reply);
    for (LineClient* c : {&tcp, &unix_client}) {
      c->send(request + "\n");
      const json remote = c->read_json();
      EXPECT_EQ(comparable(remote), comparable(local)) << request;
    }
    return local;
  }
  /// A reply without the wall-clock fields of a plan, which differ between two runs.
  static json comparable(json r) {
    if (r.contains("result") && r["result"].contains("summary")) {
      r["result"]["summary"].erase("planning_time_ms");
      r["result"]["summary"].erase("lattice_time_ms");
    }
    return r;
  }
  BoxEnv env;
  CityServices services;
  Dispatcher dispatcher;
  test::RunningServer server;
  LineClient tcp, unix_client;
};

/// The error code of a reply, after checking it is a well-formed error object; 0 for a result.
int code(const json& reply) {
  if (reply.contains("result")) return 0;
  EXPECT_TRUE(reply.contains("error")) << reply.dump();
  if (!reply.contains("error")) return 0;
  EXPECT_TRUE(reply["error"]["message"].is_string() && !reply["error"]["message"].empty())
      << reply.dump();
  return reply["error"]["code"].get<int>();
}

TEST(Conformance, EveryMethodAnswersAValidRequestAlikeInProcessAndOverSockets) {
  Fixture f(true);
  int id = 0;
  for (const MethodSpec& m : method_table()) {
    const json r = f.ask(line(++id, m, valid_params(m)));
    EXPECT_TRUE(r.contains("result")) << m.name << ": " << r.dump().substr(0, 300);
  }
}

TEST(Conformance, HelloListsTheTable) {
  Fixture f(true);
  const json r = f.ask(R"({"id":1,"method":"hello"})");
  json names = json::array();
  for (const MethodSpec& m : method_table()) names.push_back(std::string(m.name));
  EXPECT_EQ(r["result"]["methods"], names);
  EXPECT_EQ(names.size(), 11u);  // hello info sun occupied occupancy clearance sunlit
                                 // solar_power raycast shadow_volume plan (docs/protocol.md)
}

TEST(Conformance, MalformedParamsOfEveryKindGiveTheirDocumentedError) {
  Fixture f(true);
  int id = 0, checked = 0;
  for (const MethodSpec& m : method_table()) {
    const json base = valid_params(m);
    // Unknown key.
    json p = base;
    p["bogus"] = 1;
    const json unknown = f.ask(line(++id, m, p));
    EXPECT_EQ(code(unknown), ec::kInvalidParams) << m.name << ": unknown key";
    const std::string message = unknown["error"]["message"];
    EXPECT_NE(message.find("params.bogus"), std::string::npos) << message;
    for (const ParamSpec& s : m.params)  // the message names what the method takes
      EXPECT_NE(message.find(std::string(s.key)), std::string::npos) << message;
    // params not an object.
    EXPECT_EQ(code(f.ask("{\"id\":1,\"method\":\"" + std::string(m.name) + "\",\"params\":[]}")),
              ec::kInvalidParams)
        << m.name;
    int one_of = 0;
    for (const ParamSpec& s : m.params) {
      const std::string key(s.key);
      one_of += s.need == ParamNeed::one_of;
      if (s.need == ParamNeed::required) {  // missing
        p = base;
        p.erase(key);
        const json r = f.ask(line(++id, m, p));
        EXPECT_EQ(code(r), ec::kInvalidParams) << m.name << "." << key << ": missing";
        EXPECT_NE(r.dump().find(key), std::string::npos)
            << "the message names " << key << ": " << r.dump();
      }
      const auto bad = bad_values(s.kind);
      ASSERT_TRUE(bad.has_value()) << "kind " << to_string(s.kind) << " of " << m.name << "." << key
                                   << " has no malformed values listed in this suite";
      for (const Bad& b : *bad) {
        p = base;
        if (s.need == ParamNeed::one_of)  // replace the group's given member by this one
          for (const ParamSpec& o : m.params)
            if (o.need == ParamNeed::one_of) p.erase(std::string(o.key));
        p[key] = "@BAD@";
        const std::string request = line(++id, m, p, b.text);
        const json r = f.ask(request);
        EXPECT_EQ(code(r), b.code) << m.name << "." << key << " " << b.what << ": " << request
                                   << " -> " << r.dump().substr(0, 300);
        if (b.code == ec::kInvalidParams) {
          EXPECT_NE(r.dump().find("params"), std::string::npos)
              << "the message names the field: " << r.dump();
        }
        ++checked;
      }
    }
    if (one_of > 0) {  // none and two of the one_of group
      p = base;
      for (const ParamSpec& s : m.params)
        if (s.need == ParamNeed::one_of) p.erase(std::string(s.key));
      EXPECT_EQ(code(f.ask(line(++id, m, p))), ec::kInvalidParams)
          << m.name << ": none of the one_of";
      for (const ParamSpec& s : m.params)
        if (s.need == ParamNeed::one_of) p[std::string(s.key)] = valid_value(s);
      EXPECT_EQ(code(f.ask(line(++id, m, p))), ec::kInvalidParams)
          << m.name << ": all of the one_of";
    }
  }
  EXPECT_GT(checked, 100);
  // The server is alive and the connections usable after all of that.
  EXPECT_EQ(code(f.ask("{\"id\":1,\"method\":\"info\"}")), 0);
  EXPECT_EQ(f.server.server->connections(), 2u);
}

TEST(Conformance, ExpectedFailuresOfEveryMethodGiveTheirDocumentedOutcome) {
  Fixture with(true), without(false);
  const auto expected = expected_failures();
  int id = 0;
  for (const MethodSpec& m : method_table()) {
    const auto it = expected.find(std::string(m.name));
    ASSERT_NE(it, expected.end()) << m.name << ": list its expected failures in this suite";
    for (const Expected& e : it->second) {
      Fixture& f = e.without_city ? without : with;
      const std::string request = line(++id, m, e.params);
      const json r = f.ask(request);
      if (e.code) {
        EXPECT_EQ(code(r), *e.code) << request << " -> " << r.dump().substr(0, 300);
      } else {
        ASSERT_TRUE(r.contains("result")) << request << " -> " << r.dump().substr(0, 300);
        EXPECT_EQ(r["result"][e.member], e.value) << request << " -> " << r.dump().substr(0, 300);
      }
    }
  }
  EXPECT_EQ(expected.size(), method_table().size())
      << "expected failures listed for a method not in the table";
}

/// BoxEnv's world with a wall x in [-5, 5] across the whole map instead of the box: the two
/// halves are not connected, whatever the altitude band.
class WallEnv final : public shadow::Environment {
 public:
  Eigen::AlignedBox3d bounds() const override { return box_.bounds(); }
  shadow::Occupancy occupancy(const Eigen::Vector3d& p) const override {
    if (!bounds().contains(p)) return shadow::Occupancy::unknown;
    return std::abs(p.x()) <= 5.0 ? shadow::Occupancy::occupied : shadow::Occupancy::free;
  }
  double clearance(const Eigen::Vector3d& p) const override { return occupied(p) ? 0.0 : 1.0; }
  shadow::SunPosition sun(shadow::UtcTime t) const override { return box_.sun(t); }
  bool sunlit(const Eigen::Vector3d& p, shadow::UtcTime) const override { return !occupied(p); }
  double solar_power(const shadow::Pose&, shadow::UtcTime) const override { return 0.0; }

 private:
  BoxEnv box_;
};

TEST(Conformance, EveryPlanStatusIsAResult) {
  // Every status planning::plan() can return comes back as a result over the socket: those
  // of the expected failures above, a found path (the valid request) and no path (a wall).
  std::set<std::string> seen;
  Fixture f(true);
  int id = 0;
  const MethodSpec& plan = *find_method("plan");
  std::vector<json> requests = {plan_with({})};  // found
  const auto failures = expected_failures();
  for (const Expected& e : failures.at("plan"))
    if (!e.code && !e.without_city) requests.push_back(e.params);
  for (const json& p : requests) {
    const json r = f.ask(line(++id, plan, p));
    ASSERT_TRUE(r.contains("result")) << line(id, plan, p) << " -> " << r.dump().substr(0, 300);
    seen.insert(r["result"]["status"].get<std::string>());
  }
  WallEnv wall;
  test::RunningServer s(wall);
  LineClient c(s.port, 30.0);
  const json r = c.call({{"id", 1}, {"method", "plan"}, {"params", plan_with({})}});
  ASSERT_TRUE(r.contains("result")) << r.dump().substr(0, 300);
  EXPECT_EQ(r["result"]["status"], "no_path");
  seen.insert(r["result"]["status"].get<std::string>());
  // planning's list of statuses: a status added later (to_string of the next value is no
  // longer "unknown") fails here until a case of it is added.
  using planning::PlanStatus;
  std::set<std::string> all;
  for (int v = 0; std::string(planning::to_string(static_cast<PlanStatus>(v))) != "unknown"; ++v)
    all.insert(planning::to_string(static_cast<PlanStatus>(v)));
  EXPECT_EQ(seen, all);
}

}  // namespace
}  // namespace helio::server
