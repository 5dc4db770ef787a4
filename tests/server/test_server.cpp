// The server over real sockets (TCP 127.0.0.1 port 0, Unix socket in a temp dir): every
// method against the in-process BoxEnv, hand values, errors, limits, pipelining with many
// clients, slow and vanishing clients, tokens, and the graceful stop.
#include "box_env.hpp"
#include "line_client.hpp"
#include "requests.hpp"
#include "running_server.hpp"
#include "support/files.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/server/protocol.hpp"
#include "helio/server/server.hpp"
#include "helio/shadow/time.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <sys/stat.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <thread>
#include <vector>

namespace helio::server {
namespace {

using nlohmann::json;
using namespace test;  // BoxEnv, LineClient, RunningServer, kNoon, kNight, req, ...
namespace ec = error_code;

std::filesystem::path temp_dir() { return helio::test::make_temp_dir("helio-server-"); }

using Running = test::RunningServer;

/// Polls (at most ~2 s) until the server reports n open connections.
bool eventually_connections(const Server& s, std::size_t n) {
  for (int i = 0; i < 200; ++i) {
    if (s.connections() == n) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

TEST(Server, HelloAndInfoOnTcpAndUnix) {
  BoxEnv env;
  Running r(env);
  for (int which = 0; which < 2; ++which) {
    LineClient c = which == 0 ? LineClient(r.port) : LineClient(r.socket);
    const json hello = c.call(req(1, "hello"));
    ASSERT_TRUE(hello.is_object()) << hello;
    EXPECT_EQ(hello["id"], 1);
    EXPECT_EQ(hello["result"]["protocol"], 1);
    EXPECT_EQ(hello["result"]["server"], "helio");
    const json info = c.call(req("two", "info"));
    EXPECT_EQ(info["id"], "two");
    EXPECT_EQ(info["result"]["bounds"]["min"], json({-50.0, -50.0, 0.0}));
    EXPECT_EQ(info["result"]["bounds"]["max"], json({50.0, 50.0, 60.0}));
    EXPECT_TRUE(info["result"]["bundle"].is_null());
  }
}

TEST(Server, HandValuesOfEveryMethod) {
  BoxEnv env;
  Running r(env);
  LineClient c(r.port);
  auto result = [&](const json& request) {
    const json reply = c.call(request);
    EXPECT_TRUE(reply.contains("result")) << reply;
    return reply.value("result", json());
  };
  // Inside the box, in free air, below the ground, outside the mapped volume.
  EXPECT_EQ(result(req(1, "occupied", {{"point", {15, 15, 10}}}))["occupied"], true);
  EXPECT_EQ(result(req(2, "occupied", {{"point", {0, 0, 10}}}))["occupied"], false);
  EXPECT_EQ(result(req(3, "occupied",
                       {{"points", {{0, 0, -1}, {100, 0, 10}, {-40, 40, 59}}}}))["occupied"],
            json({true, true, false}));
  // The three states: box, free air, outside the mapped volume (below the ground: z < 0).
  EXPECT_EQ(result(req(30, "occupancy", {{"point", {15, 15, 10}}}))["occupancy"], "occupied");
  EXPECT_EQ(
      result(req(31, "occupancy",
                 {{"points", {{0, 0, 10}, {15, 15, 10}, {100, 0, 10}, {0, 0, -1}}}}))["occupancy"],
      json({"free", "occupied", "unknown", "unknown"}));
  // (0,0,10): ground 10 m below; box corner edge at (10,10,10) is sqrt(200) = 14.14 m: 10.
  // (0,15,40): ground 40 m; box top edge (10,15,30) is sqrt(10^2 + 10^2) = 14.1421356 m.
  const json cl = result(
      req(4, "clearance", {{"points", {{0, 0, 10}, {0, 15, 40}, {15, 15, 5}}}}))["clearance_m"];
  EXPECT_DOUBLE_EQ(cl[0].get<double>(), 10.0);
  EXPECT_NEAR(cl[1].get<double>(), std::sqrt(200.0), 1e-12);
  EXPECT_EQ(cl[2].get<double>(), 0.0);
  // Sun near the local noon of the June solstice at 52 N: azimuth within a few degrees of
  // south (180) and elevation near 90 - 52 + 23.44 = 61.4 degrees.
  const json sun = result(req(5, "sun", {{"time", kNoon}}));
  EXPECT_NEAR(sun["azimuth_deg"].get<double>(), 180.0, 5.0);
  EXPECT_NEAR(sun["elevation_deg"].get<double>(), 61.4, 0.5);
  EXPECT_EQ(sun["above_horizon"], true);
  EXPECT_EQ(sun["time_utc"], "2024-06-21T11:00:00Z");
  // North of the box, low: the ray south rises ~1.8 m per metre, hits the 30 m wall 5 m away.
  // Above the roof, or far in the south-west: lit. At night: nothing is lit.
  EXPECT_EQ(result(req(6, "sunlit", {{"point", {15, 25, 1}}, {"time", kNoon}}))["sunlit"], false);
  EXPECT_EQ(result(req(7, "sunlit",
                       {{"points", {{15, 25, 50}, {-40, -40, 5}}}, {"time", kNoon}}))["sunlit"],
            json({true, true}));
  EXPECT_EQ(result(req(8, "sunlit", {{"point", {-40, -40, 5}}, {"time", kNight}}))["sunlit"],
            false);
  // Flat panel in the sun: P = eta S G cos(zenith) = 0.2 * 0.3 * 380 * cos(apparent zenith).
  const double cosz = sun["direction_enu"][2].get<double>();
  const json p =
      result(req(9, "solar_power", {{"pose", {{"position", {-40, -40, 5}}}}, {"time", kNoon}}));
  EXPECT_NEAR(p["power_w"].get<double>(), 22.8 * cosz, 1e-9);
  const json p2 = result(req(
      10, "solar_power",
      {{"poses", {{{"position", {15, 25, 1}}}, {{"position", {-40, -40, 5}}, {"heading_deg", 90}}}},
       {"time", kNight}}));
  EXPECT_EQ(p2["power_w"], json({0.0, 0.0}));
}

TEST(Server, EveryMethodEqualsTheInProcessEnvironment) {
  BoxEnv env;
  Running r(env);
  LineClient c(r.socket);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> xy(-49, 49), z(0.5, 59);
  const shadow::UtcTime t0 = shadow::parse_iso8601("2024-06-21T04:00:00Z");
  for (int i = 0; i < 100; ++i) {
    const Eigen::Vector3d p(xy(rng), xy(rng), z(rng));
    const shadow::UtcTime t{t0.unix_s + 600.0 * i};
    const json pj = {p.x(), p.y(), p.z()};
    const std::string ts = shadow::format_iso8601(t);
    EXPECT_EQ(c.call(req(i, "occupied", {{"point", pj}}))["result"]["occupied"], env.occupied(p));
    EXPECT_EQ(c.call(req(i, "clearance", {{"point", pj}}))["result"]["clearance_m"].get<double>(),
              env.clearance(p));
    EXPECT_EQ(c.call(req(i, "sunlit", {{"point", pj}, {"time", ts}}))["result"]["sunlit"],
              env.sunlit(p, t));
    shadow::Pose pose;
    pose.position = p;
    pose.heading_rad = 0.1 * i;
    pose.bank_rad = 0.2;
    const json pose_j = {{"position", pj}, {"heading_rad", pose.heading_rad}, {"bank_rad", 0.2}};
    EXPECT_EQ(c.call(req(i, "solar_power", {{"pose", pose_j}, {"time", ts}}))["result"]["power_w"]
                  .get<double>(),
              env.solar_power(pose, t));
    EXPECT_EQ(c.call(req(i, "sun", {{"time", ts}}))["result"]["zenith_rad"].get<double>(),
              env.sun(t).zenith_rad);
  }
}

TEST(Server, MalformedRequestsGetErrorsAndTheConnectionStaysUsable) {
  BoxEnv env;
  Running r(env);
  LineClient c(r.port);
  struct Case {
    std::string line;
    int code;
    json id;
  };
  const std::vector<Case> cases = {
      {"{", ec::kParseError, nullptr},
      {"not json at all", ec::kParseError, nullptr},
      {R"({"id":1,"method":"occupied","params":{"point":[NaN,0,0]}})", ec::kParseError, nullptr},
      {std::string(200, '[') + std::string(200, ']'), ec::kParseError, nullptr},
      {"[1,2,3]", ec::kInvalidRequest, nullptr},
      {R"({"id":2})", ec::kInvalidRequest, 2},
      {R"({"id":3,"method":7})", ec::kInvalidRequest, 3},
      {R"({"id":[1],"method":"hello"})", ec::kInvalidRequest, nullptr},
      {R"({"id":4,"method":"hello","jsonrpc":"1.0"})", ec::kInvalidRequest, 4},
      {R"({"id":5,"method":"teleport"})", ec::kMethodNotFound, 5},
      {R"({"id":6,"method":"occupied","params":[1,2,3]})", ec::kInvalidParams, 6},
      {R"({"id":7,"method":"occupied","params":{}})", ec::kInvalidParams, 7},
      {R"({"id":8,"method":"occupied","params":{"point":[1,2]}})", ec::kInvalidParams, 8},
      {R"({"id":9,"method":"occupied","params":{"point":["1",2,3]}})", ec::kInvalidParams, 9},
      // 1e999 overflows a double: the JSON parser refuses the whole line.
      {R"({"id":10,"method":"occupied","params":{"point":[1e999,2,3]}})", ec::kParseError, nullptr},
      {R"({"id":10,"method":"occupied","params":{"point":[null,2,3]}})", ec::kInvalidParams, 10},
      {R"({"id":11,"method":"occupied","params":{"point":[1,2,3],"points":[]}})",
       ec::kInvalidParams, 11},
      {R"({"id":12,"method":"occupied","params":{"points":[[1,2,3],[4,5]]}})", ec::kInvalidParams,
       12},
      {R"({"id":13,"method":"sunlit","params":{"point":[1,2,3]}})", ec::kInvalidParams, 13},
      {R"({"id":13,"method":"occupancy","params":{"point":[1,2,3],"points":[]}})",
       ec::kInvalidParams, 13},
      {R"({"id":13,"method":"occupancy","params":{"point":[1,2,3],"time":0}})", ec::kInvalidParams,
       13},
      {R"({"id":14,"method":"sun","params":{"time":"2024-06-21T11:00:00"}})", ec::kInvalidParams,
       14},
      {R"({"id":15,"method":"sun","params":{"time":true}})", ec::kInvalidParams, 15},
      {R"({"id":16,"method":"sun","params":{"time":"2024-06-21T11:00:00Z","extra":1}})",
       ec::kInvalidParams, 16},
      {R"({"id":17,"method":"solar_power","params":{"pose":{"heading_deg":1},"time":"2024-06-21T11:00:00Z"}})",
       ec::kInvalidParams, 17},
      {R"({"id":18,"method":"solar_power","params":{"pose":{"position":[0,0,5],"heading_deg":1,"heading_rad":1},"time":0}})",
       ec::kInvalidParams, 18},
      {R"({"id":19,"method":"hello","params":{"protocol":2}})", ec::kInvalidParams, 19},
      {"{\"id\":20,\"method\":\"\xff\xfe\"}", ec::kParseError, nullptr},
  };
  for (const auto& k : cases) {
    c.send(k.line + "\n");
    const json reply = c.read_json();
    ASSERT_TRUE(reply.is_object()) << k.line;
    ASSERT_TRUE(reply.contains("error")) << k.line << " -> " << reply;
    EXPECT_EQ(error_code_of(reply), k.code) << k.line << " -> " << reply;
    EXPECT_EQ(reply["id"], k.id) << k.line;
    EXPECT_FALSE(reply["error"]["message"].get<std::string>().empty());
    // Still usable: a valid request right after.
    EXPECT_EQ(c.call(req(99, "hello"))["result"]["protocol"], 1) << "after " << k.line;
  }
}

TEST(Server, SixtyFourPipeliningClientsGetTheirOwnRepliesInOrder) {
  BoxEnv env;
  Running r(env);
  constexpr int kClients = 64, kRequests = 40;
  std::atomic<int> ok{0}, bad{0};
  std::vector<std::thread> threads;
  for (int ci = 0; ci < kClients; ++ci) {
    threads.emplace_back([&, ci] {
      try {
        LineClient c = ci % 2 ? LineClient(r.port) : LineClient(r.socket);
        // Every request is written before any reply is read (all in flight at once).
        std::string all;
        std::vector<Eigen::Vector3d> pts;
        for (int k = 0; k < kRequests; ++k) {
          const Eigen::Vector3d p(-45 + (ci * 7 + k * 3) % 90, -45 + (ci * 11 + k * 5) % 90, 1 + k);
          pts.push_back(p);
          const char* method = k % 2 ? "occupied" : "clearance";
          all += req(ci * 1000 + k, method, {{"point", {p.x(), p.y(), p.z()}}}).dump() + "\n";
        }
        c.send(all);
        for (int k = 0; k < kRequests; ++k) {
          const json reply = c.read_json();
          const bool good = reply.is_object() && reply["id"] == ci * 1000 + k &&
                            (k % 2 ? reply["result"]["occupied"] == env.occupied(pts[k])
                                   : reply["result"]["clearance_m"] == env.clearance(pts[k]));
          (good ? ok : bad)++;
        }
      } catch (const std::exception&) {
        bad++;
      }
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(bad.load(), 0);
  EXPECT_EQ(ok.load(), kClients * kRequests);
}

TEST(Server, ClientVanishingMidRequestDoesNotHurtOthers) {
  BoxEnv env;
  Running r(env);
  for (int i = 0; i < 5; ++i) {
    LineClient gone(i % 2 ? LineClient(r.port) : LineClient(r.socket));
    gone.send(R"({"id":1,"method":"occupied","params":{"point":[1,)");
    gone.close();
  }
  {
    // A client that sends a big batch and leaves without reading the reply.
    LineClient rude(r.port);
    json pts = json::array();
    for (int i = 0; i < 20000; ++i) pts.push_back({i % 90 - 45, 0, 5});
    rude.send_json(req(1, "clearance", {{"points", pts}}));
    rude.close();
  }
  LineClient c(r.port);
  EXPECT_EQ(c.call(req(2, "hello"))["result"]["server"], "helio");
  c.close();
  EXPECT_TRUE(eventually_connections(*r.server, 0));
}

TEST(Server, SlowClientDoesNotBlockOthers) {
  BoxEnv env;
  ServerOptions o;
  o.threads = 1;  // even with one I/O thread
  Running r(env, o);
  LineClient slow(r.port);
  const std::string line = req(1, "occupied", {{"point", {15, 15, 10}}}).dump();
  // All but the newline, one byte at a time; others are served between the bytes.
  LineClient fast(r.socket);
  for (std::size_t i = 0; i < line.size(); ++i) {
    slow.send(std::string(1, line[i]));
    if (i % 10 == 0) {
      EXPECT_EQ(fast.call(req(int(i), "hello"))["id"], int(i));
    }
  }
  slow.send("\n");
  const json reply = slow.read_json();
  EXPECT_EQ(reply["id"], 1);
  EXPECT_EQ(reply["result"]["occupied"], true);
}

TEST(Server, OversizeRequestGetsAnErrorAndIsClosed) {
  BoxEnv env;
  ServerOptions o;
  o.limits.max_request_bytes = 1024;
  Running r(env, o);
  {
    LineClient c(r.port);
    c.send(std::string(4096, ' '));  // no newline: the line can only grow
    const json reply = c.read_json();
    ASSERT_TRUE(reply.is_object());
    EXPECT_EQ(error_code_of(reply), ec::kLimitExceeded);
    EXPECT_TRUE(reply["id"].is_null());
    EXPECT_TRUE(c.closed_by_peer());
  }
  {
    // One complete line over the limit, sent with a request after it: not answered.
    LineClient c(r.socket);
    json pts = json::array();
    for (int i = 0; i < 200; ++i) pts.push_back({1.5, 2.5, 3.5});
    c.send(req(5, "occupied", {{"points", pts}}).dump() + "\n" + req(6, "hello").dump() + "\n");
    const json reply = c.read_json();
    EXPECT_EQ(error_code_of(reply), ec::kLimitExceeded);
    EXPECT_TRUE(c.closed_by_peer());
  }
  LineClient c(r.port);
  EXPECT_EQ(c.call(req(7, "hello"))["result"]["protocol"], 1);
}

TEST(Server, BatchLimitIsAnInvalidParamsError) {
  BoxEnv env;
  ServerOptions o;
  o.limits.max_batch_points = 10;
  Running r(env, o);
  LineClient c(r.port);
  json pts = json::array();
  for (int i = 0; i < 11; ++i) pts.push_back({0, 0, 5});
  EXPECT_EQ(error_code_of(c.call(req(1, "occupied", {{"points", pts}}))), ec::kInvalidParams);
  pts.erase(pts.begin());
  EXPECT_EQ(c.call(req(2, "occupied", {{"points", pts}}))["result"]["occupied"].size(), 10u);
}

TEST(Server, TokenIsRequiredAndAWrongOneClosesTheConnection) {
  BoxEnv env;
  ServerOptions o;
  o.token = "correct-horse-battery-staple";
  Running r(env, o);
  {
    LineClient c(r.port);
    const json reply = c.call(req(1, "hello", {{"token", "correct-horse-battery-stapLe"}}));
    EXPECT_EQ(error_code_of(reply), ec::kUnauthorized);
    EXPECT_TRUE(c.closed_by_peer());
  }
  {
    LineClient c(r.socket);
    EXPECT_EQ(error_code_of(c.call(req(1, "info"))), ec::kUnauthorized);
    EXPECT_TRUE(c.closed_by_peer());
  }
  {
    LineClient c(r.port);
    EXPECT_EQ(error_code_of(c.call(req(1, "hello"))), ec::kUnauthorized);
  }
  LineClient c(r.port);
  const json hello = c.call(req(1, "hello", {{"token", o.token}}));
  EXPECT_EQ(hello["result"]["authenticated"], true);
  EXPECT_EQ(c.call(req(2, "occupied", {{"point", {15, 15, 10}}}))["result"]["occupied"], true);
}

TEST(Server, ConstantTimeEqualIsEquality) {
  EXPECT_TRUE(constant_time_equal("", ""));
  EXPECT_TRUE(constant_time_equal("abc", "abc"));
  EXPECT_FALSE(constant_time_equal("abc", "abd"));
  EXPECT_FALSE(constant_time_equal("abc", "ab"));
  EXPECT_FALSE(constant_time_equal("ab", "abc"));
  EXPECT_FALSE(constant_time_equal(std::string("a\0b", 3), std::string("a\0c", 3)));
}

TEST(Server, NonLoopbackNeedsAToken) {
  BoxEnv env;
  {
    Server s(env, ServerOptions{});
    EXPECT_THROW(s.listen_tcp("0.0.0.0", 0), RangeError);
    EXPECT_THROW(s.listen_tcp("::", 0), RangeError);
    EXPECT_THROW(s.listen_tcp("not-an-address", 0), RangeError);
    EXPECT_NE(s.listen_tcp("::ffff:127.0.0.1", 0), 0);
  }
  ServerOptions o;
  o.token = "0123456789abcdef";
  Server s(env, o);
  EXPECT_NE(s.listen_tcp("0.0.0.0", 0), 0);
}

TEST(Server, UnixSocketHasMode0600AndIsRemoved) {
  BoxEnv env;
  const auto dir = temp_dir();
  const auto path = dir / "s.sock";
  {
    Server s(env, ServerOptions{});
    s.listen_unix(path);
    struct stat st {};
    ASSERT_EQ(::stat(path.c_str(), &st), 0);
    EXPECT_TRUE(S_ISSOCK(st.st_mode));
    EXPECT_EQ(st.st_mode & 0777, 0600u);
    // A second server on the same live path is refused.
    Server other(env, ServerOptions{});
    EXPECT_THROW(other.listen_unix(path), InputError);
  }
  EXPECT_FALSE(std::filesystem::exists(path));
  // A regular file is never replaced.
  { std::ofstream(dir / "file") << "x"; }
  Server s(env, ServerOptions{});
  EXPECT_THROW(s.listen_unix(dir / "file"), InputError);
  std::filesystem::remove_all(dir);
}

TEST(Server, ConnectionsOverTheLimitAreRefused) {
  BoxEnv env;
  ServerOptions o;
  o.limits.max_connections = 2;
  Running r(env, o);
  LineClient a(r.port), b(r.socket);
  EXPECT_EQ(a.call(req(1, "hello"))["id"], 1);
  EXPECT_EQ(b.call(req(2, "hello"))["id"], 2);
  LineClient third(r.port);
  const json reply = third.read_json();
  ASSERT_TRUE(reply.is_object());
  EXPECT_EQ(error_code_of(reply), ec::kLimitExceeded);
  EXPECT_TRUE(third.closed_by_peer());
  a.close();
  ASSERT_TRUE(eventually_connections(*r.server, 1));
  LineClient fourth(r.port);
  EXPECT_EQ(fourth.call(req(4, "hello"))["id"], 4);
}

TEST(Server, IdleConnectionsAreClosed) {
  BoxEnv env;
  ServerOptions o;
  o.limits.idle_timeout_s = 0.2;
  Running r(env, o);
  LineClient c(r.port);
  EXPECT_EQ(c.call(req(1, "hello"))["id"], 1);
  EXPECT_TRUE(c.closed_by_peer());  // bounded by the client's 5 s receive timeout
}

TEST(Server, StopAnswersTheRequestInFlightThenEnds) {
  BoxEnv env;
  ServerOptions o;
  o.threads = 2;
  Server server(env, o);
  const auto port = server.listen_tcp("127.0.0.1", 0);
  server.start();
  LineClient idle(port);
  EXPECT_EQ(idle.call(req(0, "hello"))["id"], 0);
  LineClient busy(port);
  env.close_gate();
  busy.send_json(req(1, "sunlit", {{"point", {-40, -40, 5}}, {"time", kNoon}}));
  ASSERT_TRUE(env.wait_entered(std::chrono::seconds(5)));
  server.stop();
  env.open_gate();
  const json reply = busy.read_json();
  EXPECT_EQ(reply["id"], 1);
  EXPECT_EQ(reply["result"]["sunlit"], true);
  EXPECT_TRUE(busy.closed_by_peer());
  EXPECT_TRUE(idle.closed_by_peer());
  server.wait();
  EXPECT_EQ(server.connections(), 0u);
  EXPECT_THROW(LineClient{port}, std::system_error);
}

}  // namespace
}  // namespace helio::server
