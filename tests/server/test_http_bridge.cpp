// The HTTP bridge (helio/server/http_bridge.hpp) in process, over real sockets: POST /rpc
// answers what the socket server answers for the same request line (both on one BoxEnv, the
// socket server's reply is the truth), the token rule, the loopback rule, the viewer's static
// files (types, traversal refused, a missing directory), the /api/ endpoints without content,
// and a server that survives clients sending junk or closing mid-request.
#include "box_env.hpp"
#include "city_fixture.hpp"
#include "line_client.hpp"
#include "requests.hpp"
#include "running_server.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/server/http_bridge.hpp"

#include <gtest/gtest.h>
#include <httplib.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <filesystem>
#include <fstream>
#include <future>
#include <string>
#include <vector>

namespace helio::server {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace test;  // BoxEnv, LineClient, RunningServer, kNoon, req, ...

/// A bridge on 127.0.0.1 at a free port over `env`, stopped at destruction.
struct RunningBridge {
  RunningBridge(const shadow::Environment& env, ServerOptions options = {},
                CityServices services = {}, HttpContent content = {}) {
    if (options.threads == 0) options.threads = 2;
    if (options.workers == 0) options.workers = 2;
    bridge = std::make_unique<HttpBridge>(env, options, std::nullopt, std::move(services),
                                          std::move(content));
    port = bridge->listen("127.0.0.1", 0);
    bridge->start();
  }
  ~RunningBridge() {
    bridge->stop();
    bridge->wait();
  }
  httplib::Client client(double timeout_s = 30.0) const {
    httplib::Client c("127.0.0.1", port);
    c.set_read_timeout(static_cast<time_t>(timeout_s), 0);
    return c;
  }
  std::unique_ptr<HttpBridge> bridge;
  std::uint16_t port = 0;
};

/// A reply without its wall-clock fields (they differ between any two runs).
json without_timing(json j) {
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end();) {
      const std::string& k = it.key();
      if (k.size() > 8 && k.compare(k.size() - 8, 8, "_time_ms") == 0) {  // planning_, lattice_
        it = j.erase(it);
      } else {
        *it = without_timing(*it);
        ++it;
      }
    }
  } else if (j.is_array()) {
    for (auto& e : j) e = without_timing(e);
  }
  return j;
}

json plan_params(const json& start, const json& goal) {
  return {{"name", "box"},
          {"vehicle", {{"z_min_m", 20}, {"z_max_m", 40}, {"speed_mps", 12}}},
          {"planning", {{"planner", "astar"}, {"resolution_m", 10}}},
          {"mission", {{"start", start}, {"goal", goal}, {"departure", kNoon}}}};
}

/// Request lines of every kind the bridge must answer as the socket does.
std::vector<std::string> request_lines() {
  return {
      req(1, "info").dump(),
      req(2, "occupied", {{"points", {{15, 15, 5}, {0, 0, 5}, {-45, 45, 59}, {100, 0, 0}}}}).dump(),
      req(3, "sunlit", {{"points", {{0, 0, 40}, {15, 5, 5}, {15, 25, 5}}}, {"time", kNoon}}).dump(),
      req("p", "plan", plan_params({-45, -45, 20}, {45, 45, 20})).dump(),
      req(5, "clearance", {{"point", {0, 0, 10}}}).dump(),
      req(6, "raycast", {{"origin", {0, 15, 10}}, {"direction", {1, 0, 0}}}).dump(),
      R"({"jsonrpc":"2.0","id":7,"method":"occupied","params":{"point":[1,2})",  // malformed
      "[1, 2, 3]",                                                               // not an object
      req(9, "no_such_method").dump(),
      req(10, "occupied", {{"point", {1, "x", 3}}}).dump(),  // invalid params
      req(11, "sunlit", {{"point", {0, 0, 40}}, {"time", "2024-06-21T11:00:00"}}).dump(),
  };
}

TEST(HttpBridge, RpcRepliesEqualTheSocketServersForEveryKindOfRequest) {
  BoxEnv env;
  RunningServer socket(env, {}, {box_city()});
  RunningBridge http(env, {}, {box_city()});
  LineClient line(socket.port, 30.0);
  auto client = http.client();
  for (const std::string& request : request_lines()) {
    line.send(request + "\n");
    const auto expected_line = line.read_line();
    ASSERT_TRUE(expected_line) << request;
    const json expected = json::parse(*expected_line);
    const auto res = client.Post("/rpc", request, "application/json");
    ASSERT_TRUE(res) << request << ": " << httplib::to_string(res.error());
    EXPECT_EQ(res->status, 200) << request;
    EXPECT_EQ(res->get_header_value("Content-Type"), "application/json") << request;
    const json got = json::parse(res->body, nullptr, false);
    EXPECT_EQ(without_timing(got), without_timing(expected)) << request;
  }
  // curl -d sends application/x-www-form-urlencoded: the body is still the request.
  const auto form = client.Post("/rpc", request_lines()[1], "application/x-www-form-urlencoded");
  ASSERT_TRUE(form);
  line.send(request_lines()[1] + "\n");
  EXPECT_EQ(json::parse(form->body), json::parse(*line.read_line()));
  // The checks above cover what the list claims: a result, each error code.
  const auto code = [&](const std::string& r) {
    return json::parse(client.Post("/rpc", r, "application/json")->body);
  };
  EXPECT_EQ(code(request_lines()[3])["result"]["status"], "found");
  EXPECT_EQ(error_code_of(code(request_lines()[6])), error_code::kParseError);
  EXPECT_EQ(error_code_of(code(request_lines()[7])), error_code::kInvalidRequest);
  EXPECT_EQ(error_code_of(code(request_lines()[8])), error_code::kMethodNotFound);
  EXPECT_EQ(error_code_of(code(request_lines()[9])), error_code::kInvalidParams);
}

TEST(HttpBridge, SlowRequestsKeepTheTimeLimitOfTheSocketServer) {
  BoxEnv env;
  ServerOptions o;
  o.limits.max_request_time_s = 1e-6;  // every plan is past its limit
  RunningServer socket(env, o);
  RunningBridge http(env, o);
  const std::string request = req(1, "plan", plan_params({-45, -45, 20}, {45, 45, 20})).dump();
  LineClient line(socket.port, 30.0);
  const json expected = line.call(json::parse(request));
  ASSERT_EQ(error_code_of(expected), error_code::kTimeLimit) << expected.dump();
  const auto res = http.client().Post("/rpc", request, "application/json");
  ASSERT_TRUE(res);
  EXPECT_EQ(json::parse(res->body), expected);
}

/// BoxEnv whose sun() blocks while the gate is closed (shadow_volume calls it on the worker).
class SunGatedEnv final : public shadow::Environment {
 public:
  Eigen::AlignedBox3d bounds() const override { return box_.bounds(); }
  shadow::Occupancy occupancy(const Eigen::Vector3d& p) const override { return box_.occupancy(p); }
  double clearance(const Eigen::Vector3d& p) const override { return box_.clearance(p); }
  bool sunlit(const Eigen::Vector3d& p, shadow::UtcTime t) const override {
    return box_.sunlit(p, t);
  }
  double solar_power(const shadow::Pose& pose, shadow::UtcTime t) const override {
    return box_.solar_power(pose, t);
  }
  shadow::SunPosition sun(shadow::UtcTime t) const override {
    gate.hold();
    return box_.sun(t);
  }
  mutable Gate gate;

 private:
  BoxEnv box_;
};

/// A shadow_volume reply with its triangles in one order: each rotated to start at its
/// smallest vertex index, the list sorted. Two computations of the same volume may list the
/// same triangles in different orders and rotations (seen with two running at once).
json canonical_volume(json reply) {
  if (!reply.contains("result") || !reply["result"].contains("triangles")) return reply;
  std::vector<std::array<int, 3>> tris;
  for (const auto& t : reply["result"]["triangles"]) {
    std::array<int, 3> a{t[0].get<int>(), t[1].get<int>(), t[2].get<int>()};
    std::rotate(a.begin(), std::min_element(a.begin(), a.end()), a.end());
    tris.push_back(a);
  }
  std::sort(tris.begin(), tris.end());
  reply["result"]["triangles"] = tris;
  return reply;
}

TEST(HttpBridge, AFullQueueOfSlowRequestsAnswersBusyAsTheSocketServer) {
  SunGatedEnv env;
  ServerOptions o;
  o.workers = 1;
  o.limits.max_queued_jobs = 0;  // one slow request at a time, none waiting
  o.limits.max_request_time_s = 60;
  RunningServer socket(env, o, {box_city()});
  RunningBridge http(env, o, {box_city()});
  const json volume = req(1, "shadow_volume", {{"building", 0}, {"time", kNoon}});
  env.gate.close();
  // The bridge's one worker is held at the gate by a first request.
  auto first = std::async(std::launch::async, [&] {
    return http.client().Post("/rpc", volume.dump(), "application/json");
  });
  ASSERT_TRUE(env.gate.wait_inside(1));
  const auto busy = http.client().Post("/rpc", volume.dump(), "application/json");
  ASSERT_TRUE(busy);
  EXPECT_EQ(error_code_of(json::parse(busy->body)), error_code::kBusy) << busy->body;
  // The socket server, its worker held the same way, answers the same.
  LineClient a(socket.port, 30.0), b(socket.port, 30.0);
  a.send_json(volume);
  ASSERT_TRUE(env.gate.wait_inside(2));
  EXPECT_EQ(json::parse(busy->body), b.call(volume));
  env.gate.open();
  const auto done = first.get();
  ASSERT_TRUE(done);
  EXPECT_EQ(canonical_volume(json::parse(done->body)), canonical_volume(a.read_json()));
  EXPECT_EQ(json::parse(done->body)["result"]["status"], "ok");
}

TEST(HttpBridge, TokenIsRequiredAsABearerHeaderOnRpcAndApi) {
  BoxEnv env;
  ServerOptions o;
  o.token = "a-token-of-at-least-16";
  RunningServer socket(env, o);
  HttpContent content;
  content.tiles_json = [] { return std::string("{}"); };
  RunningBridge http(env, o, {}, content);
  auto c = http.client();
  const std::string info = req(1, "info").dump();
  for (const auto& headers :
       {httplib::Headers{}, httplib::Headers{{"Authorization", "Bearer wrong-token-of-24-chars"}},
        httplib::Headers{{"Authorization", o.token}}}) {
    const auto rpc = c.Post("/rpc", headers, info, "application/json");
    ASSERT_TRUE(rpc);
    EXPECT_EQ(rpc->status, 401);
    EXPECT_EQ(error_code_of(json::parse(rpc->body)), error_code::kUnauthorized) << rpc->body;
    const auto api = c.Get("/api/tiles", headers);
    ASSERT_TRUE(api);
    EXPECT_EQ(api->status, 401);
    EXPECT_EQ(error_code_of(json::parse(api->body)), error_code::kUnauthorized) << api->body;
  }
  // The viewer's files need none (no viewer directory here: 404, not 401).
  EXPECT_EQ(c.Get("/index.html")->status, 404);
  const httplib::Headers right{{"Authorization", "Bearer " + o.token}};
  const auto rpc = c.Post("/rpc", right, info, "application/json");
  ASSERT_TRUE(rpc);
  EXPECT_EQ(rpc->status, 200);
  // The socket server after hello with the token answers the same.
  LineClient line(socket.port);
  ASSERT_TRUE(line.call(req(0, "hello", {{"token", o.token}})).contains("result"));
  EXPECT_EQ(json::parse(rpc->body), line.call(json::parse(info)));
  const auto api = c.Get("/api/tiles", right);
  ASSERT_TRUE(api);
  EXPECT_EQ(api->status, 200);
  EXPECT_EQ(api->body, "{}");
}

TEST(HttpBridge, NonLoopbackAddressNeedsAToken) {
  BoxEnv env;
  HttpBridge open(env, {}, std::nullopt, {}, {});
  EXPECT_THROW(open.listen("0.0.0.0", 0), RangeError);
  EXPECT_THROW(open.listen("not-an-address", 0), RangeError);
  ServerOptions o;
  o.token = "a-token-of-at-least-16";
  HttpBridge guarded(env, o, std::nullopt, {}, {});
  EXPECT_GT(guarded.listen("0.0.0.0", 0), 0);
}

/// A viewer directory with one file of each served type and a secret beside it.
struct ViewerDir {
  ViewerDir() {
    fs::create_directories(root / "dist" / "assets");
    for (const auto& [name, text] : files) std::ofstream(root / "dist" / name) << text;
    std::ofstream(root / "secret.txt") << "the secret beside the viewer";
  }
  ~ViewerDir() { fs::remove_all(root); }
  fs::path dist() const { return root / "dist"; }
  fs::path root = helio::test::make_temp_dir("helio_http_viewer_");
  std::vector<std::pair<std::string, std::string>> files = {
      {"index.html", "<!doctype html><title>helio</title>"},
      {"assets/main.js", "console.log(1);"},
      {"assets/three.module.mjs", "export {};"},
      {"style.css", "body{}"},
      {"data.json", "{\"a\":1}"},
      {"model.glb", std::string("glTF\x02\0\0\0", 8)},
      {"icon.png", "\x89PNG"},
      {"icon.svg", "<svg/>"},
  };
};

/// A raw HTTP exchange: `request` as bytes, the whole answer until the server closes.
std::string raw_exchange(std::uint16_t port, const std::string& request) {
  asio::io_context io;
  asio::ip::tcp::socket s(io);
  s.connect({asio::ip::make_address("127.0.0.1"), port});
  asio::write(s, asio::buffer(request));
  std::string out;
  std::error_code ec;
  asio::read(s, asio::dynamic_buffer(out), ec);
  return out;
}

TEST(HttpBridge, ServesTheViewerFilesWithTheirTypesAndRefusesTraversal) {
  BoxEnv env;
  ViewerDir v;
  HttpContent content;
  content.viewer_dir = v.dist();
  RunningBridge http(env, {}, {}, content);
  auto c = http.client();
  const auto index = c.Get("/");
  ASSERT_TRUE(index);
  EXPECT_EQ(index->status, 200);
  EXPECT_EQ(index->body, v.files[0].second);
  EXPECT_EQ(index->get_header_value("Content-Type"), "text/html; charset=utf-8");
  const std::vector<std::pair<std::string, std::string>> types = {
      {"assets/main.js", "text/javascript; charset=utf-8"},
      {"assets/three.module.mjs", "text/javascript; charset=utf-8"},
      {"style.css", "text/css; charset=utf-8"},
      {"data.json", "application/json"},
      {"model.glb", "model/gltf-binary"},
      {"icon.png", "image/png"},
      {"icon.svg", "image/svg+xml"}};
  for (std::size_t i = 0; i < types.size(); ++i) {
    const auto r = c.Get("/" + types[i].first);
    ASSERT_TRUE(r) << types[i].first;
    EXPECT_EQ(r->status, 200) << types[i].first;
    EXPECT_EQ(r->body, v.files[i + 1].second) << types[i].first;
    EXPECT_EQ(r->get_header_value("Content-Type"), types[i].second) << types[i].first;
  }
  EXPECT_EQ(c.Get("/no_such_file.js")->status, 404);
  // Up and out of the directory, plainly, percent-encoded and under a subdirectory: refused,
  // and the secret never sent.
  const auto get = [&](const std::string& path) {
    return raw_exchange(http.port,
                        "GET " + path + " HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
  };
  for (const std::string path : {"/../secret.txt", "/%2e%2e/secret.txt", "/assets/../../secret.txt",
                                 "/assets/%2E%2E/%2e%2e/secret.txt", "/../dist/index.html"}) {
    const std::string answer = get(path);
    EXPECT_EQ(answer.rfind("HTTP/1.1 403", 0), 0u) << path << ": " << answer.substr(0, 200);
    EXPECT_EQ(answer.find("the secret"), std::string::npos) << path;
  }
  // An encoded slash is either decoded (then refused) or part of a name (then not found).
  const std::string slash = get("/..%2fsecret.txt");
  EXPECT_TRUE(slash.rfind("HTTP/1.1 403", 0) == 0 || slash.rfind("HTTP/1.1 404", 0) == 0) << slash;
  EXPECT_EQ(slash.find("the secret"), std::string::npos);
}

TEST(HttpBridge, MissingViewerDirectoryIsNamedAndTheRestStillAnswers) {
  BoxEnv env;
  HttpContent content;
  content.viewer_dir = "/nonexistent/helio/viewer/dist";
  RunningBridge http(env, {}, {}, content);
  auto c = http.client();
  const auto page = c.Get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 404);
  EXPECT_NE(page->body.find("/nonexistent/helio/viewer/dist"), std::string::npos) << page->body;
  const auto rpc =
      c.Post("/rpc", req(1, "occupied", {{"point", {15, 15, 5}}}).dump(), "text/plain");
  ASSERT_TRUE(rpc);
  EXPECT_EQ(json::parse(rpc->body)["result"]["occupied"], true) << rpc->body;
  // Endpoints without content say so in a JSON error.
  for (const std::string path :
       {"/api/scene.glb", "/api/tiles", "/api/tiles/1_2.glb", "/api/replay", "/api/nothing"}) {
    const auto r = c.Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 404) << path;
    const json e = json::parse(r->body, nullptr, false);
    EXPECT_EQ(e["error"]["status"], 404) << path << ": " << r->body;
    EXPECT_FALSE(e["error"]["message"].get<std::string>().empty()) << path;
  }
}

TEST(HttpBridge, ApiProvidersAreServedWithTheirTypesAndErrors) {
  BoxEnv env;
  const fs::path dir = helio::test::make_temp_dir("helio_http_api_");
  std::ofstream(dir / "replay.json") << R"({"steps":[]})";
  HttpContent content;
  content.scene_glb = [] { return std::string("glTF-bytes"); };
  content.tile_glb = [](const std::string& id) -> std::optional<std::string> {
    if (id == "391000_5817500") return "tile " + id;
    if (id == "bad") throw InputError("tile 'bad' is corrupt");
    return std::nullopt;
  };
  content.replay_file = dir / "replay.json";
  RunningBridge http(env, {}, {}, content);
  auto c = http.client();
  const auto scene = c.Get("/api/scene.glb");
  EXPECT_EQ(scene->body, "glTF-bytes");
  EXPECT_EQ(scene->get_header_value("Content-Type"), "model/gltf-binary");
  EXPECT_EQ(c.Get("/api/tiles/391000_5817500.glb")->body, "tile 391000_5817500");
  const auto unknown = c.Get("/api/tiles/1_2.glb");
  EXPECT_EQ(unknown->status, 404);
  EXPECT_NE(json::parse(unknown->body)["error"]["message"].get<std::string>().find("'1_2'"),
            std::string::npos)
      << unknown->body;
  const auto bad = c.Get("/api/tiles/bad.glb");
  EXPECT_EQ(bad->status, 500);
  EXPECT_NE(bad->body.find("tile 'bad' is corrupt"), std::string::npos) << bad->body;
  const auto replay = c.Get("/api/replay");
  EXPECT_EQ(replay->body, R"({"steps":[]})");
  EXPECT_EQ(replay->get_header_value("Content-Type"), "application/json");
  fs::remove_all(dir);
}

TEST(HttpBridge, SurvivesJunkAndClientsClosingMidRequest) {
  BoxEnv env;
  ServerOptions o;
  o.limits.max_request_bytes = 4096;
  RunningBridge http(env, o);
  // Junk, a request line without headers' end, a body cut short, a header too long: each
  // client closes; the server answers or drops it and goes on.
  const std::vector<std::string> junk = {
      std::string("\x00\xff\xfe garbage \r\n\r\n", 16),
      "GET / HTTP/1.1\r\nHost: x\r\n",
      "POST /rpc HTTP/1.1\r\nHost: x\r\nContent-Length: 1000\r\n\r\n{\"id\":1,",
      "POST /rpc HTTP/1.1\r\nContent-Length: -5\r\n\r\n",
      "POST /rpc HTTP/1.1\r\nX: " + std::string(100000, 'a') + "\r\n\r\n",
  };
  for (const auto& j : junk) {
    asio::io_context io;
    asio::ip::tcp::socket s(io);
    s.connect({asio::ip::make_address("127.0.0.1"), http.port});
    std::error_code ec;
    asio::write(s, asio::buffer(j), ec);
    s.close();
  }
  // A body over the request limit: 413 with the socket server's too-large reply.
  auto c = http.client();
  const auto big = c.Post("/rpc", std::string(5000, ' '), "application/json");
  ASSERT_TRUE(big);
  EXPECT_EQ(big->status, 413);
  EXPECT_EQ(error_code_of(json::parse(big->body)), error_code::kLimitExceeded) << big->body;
  // HTTP's own errors elsewhere: JSON with the status.
  const auto elsewhere = c.Post("/elsewhere", std::string(5000, ' '), "text/plain");
  ASSERT_TRUE(elsewhere);
  EXPECT_EQ(elsewhere->status, 413);
  EXPECT_EQ(json::parse(elsewhere->body)["error"]["status"], 413) << elsewhere->body;
  const auto no_route = c.Post("/elsewhere", "x", "text/plain");
  ASSERT_TRUE(no_route);
  EXPECT_EQ(no_route->status, 404);
  EXPECT_EQ(json::parse(no_route->body)["error"]["status"], 404) << no_route->body;
  const auto r = c.Post("/rpc", req(1, "occupied", {{"point", {15, 15, 5}}}).dump(), "text/plain");
  ASSERT_TRUE(r);
  EXPECT_EQ(json::parse(r->body)["result"]["occupied"], true);
}

TEST(HttpBridge, AFormEncodedBodyIsReadAsAnyBody) {
  // curl -d sends application/x-www-form-urlencoded; httplib's own reading refuses such a
  // body over 8 KiB. Under the request limit it is answered as any body, the same as JSON's.
  BoxEnv env;
  RunningBridge http(env, ServerOptions{});
  json pts = json::array();
  for (int i = 0; i < 900; ++i) pts.push_back({15.0 + 1e-3 * i, 15.0, 5.0});
  const std::string body = req(2, "occupied", {{"points", pts}}).dump();
  ASSERT_GT(body.size(), 8192u);
  auto c = http.client();
  const auto form = c.Post("/rpc", body, "application/x-www-form-urlencoded");
  const auto as_json = c.Post("/rpc", body, "application/json");
  ASSERT_TRUE(form && as_json);
  EXPECT_EQ(form->status, 200) << form->body;
  EXPECT_EQ(json::parse(form->body)["result"]["occupied"].size(), 900u);
  EXPECT_EQ(form->body, as_json->body);
}

}  // namespace
}  // namespace helio::server
