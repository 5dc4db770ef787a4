// Slow requests (plan, shadow_volume) over real sockets: they run on the worker pool, never on
// the I/O threads; the per-request time limit answers -32003 and keeps the connection usable;
// replies stay in request order; a full queue answers -32004 at once; a client that leaves
// while its slow request runs harms nobody; stop() drains them.
//
// A gate in the environment's sun() (which shadow_volume calls once, on the worker, before
// the CGAL construction, and which sunlit does not call) holds a shadow_volume request in
// flight for as long as a test needs, without timing anything.
#include "box_env.hpp"
#include "city_fixture.hpp"
#include "line_client.hpp"
#include "requests.hpp"
#include "running_server.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/server/protocol.hpp"
#include "helio/server/server.hpp"
#include "helio/shadow/time.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

namespace helio::server {
namespace {

using nlohmann::json;
using namespace test;  // BoxEnv, LineClient, RunningServer, kNoon, kNight, req, ...
namespace ec = error_code;

/// BoxEnv whose sun() can be made to block; every other method answers at once, except
/// clearance() after clearance_unready(): it then says its map is not built, and the first
/// call blocks at the same gate (as if building it) before it answers.
class SunGatedEnv final : public shadow::Environment {
 public:
  Eigen::AlignedBox3d bounds() const override { return box_.bounds(); }
  shadow::Occupancy occupancy(const Eigen::Vector3d& p) const override { return box_.occupancy(p); }
  double clearance(const Eigen::Vector3d& p) const override {
    if (!clearance_ready_) {
      hold();
      clearance_ready_ = true;
    }
    return box_.clearance(p);
  }
  /// What the server is told through CityServices::clearance_ready.
  bool clearance_ready() const { return clearance_ready_; }
  void clearance_unready() { clearance_ready_ = false; }
  bool sunlit(const Eigen::Vector3d& p, shadow::UtcTime t) const override {
    return box_.sunlit(p, t);
  }
  double solar_power(const shadow::Pose& pose, shadow::UtcTime t) const override {
    return box_.solar_power(pose, t);
  }
  shadow::SunPosition sun(shadow::UtcTime t) const override {
    hold();
    return box_.sun(t);
  }

  void close_gate() { gate_.close(); }
  void open_gate() { gate_.open(); }
  /// Waits (at most 10 s) until exactly n calls are blocked at the gate.
  bool wait_inside(int n) const { return gate_.wait_inside(n); }
  int inside() const { return gate_.inside(); }
  const BoxEnv& box() const { return box_; }

 private:
  void hold() const { gate_.hold(); }
  BoxEnv box_;
  mutable std::atomic<bool> clearance_ready_{true};
  mutable test::Gate gate_;
};

/// A running server over the box city with two workers unless `o` says otherwise.
struct SlowServer : test::RunningServer {
  SlowServer(const shadow::Environment& env, ServerOptions o,
             std::function<bool()> clearance_ready = {})
      : RunningServer(env, two_workers(o),
                      CityServices{test::box_city(), std::move(clearance_ready)}) {}
  static ServerOptions two_workers(ServerOptions o) {
    if (o.workers == 0) o.workers = 2;
    return o;
  }
};

/// A started server over the box city that the test stops itself (RunningServer stops on
/// destruction only).
struct StoppableServer {
  StoppableServer(const shadow::Environment& env, const ServerOptions& o)
      : server(env, o, std::nullopt, CityServices{test::box_city()}) {
    port = server.listen_tcp("127.0.0.1", 0);
    server.start();
  }
  Server server;
  std::uint16_t port = 0;
};

ServerOptions with_limit(double seconds) {
  ServerOptions o;
  o.limits.max_request_time_s = seconds;
  return o;
}

json shadow_volume(int id) { return req(id, "shadow_volume", {{"building", 0}, {"time", kNoon}}); }
// BoxEnv hand values (box_env.hpp): at noon the point north of the box, low, is in its
// shadow; a point far in the south-west is lit.
json sunlit_shaded(int id) { return req(id, "sunlit", {{"point", {15, 25, 1}}, {"time", kNoon}}); }
json sunlit_lit(int id) { return req(id, "sunlit", {{"point", {-40, -40, 5}}, {"time", kNoon}}); }
json plan_request(int id) {
  return req(
      id, "plan",
      {{"name", "box"},
       {"vehicle", {{"z_min_m", 20}, {"z_max_m", 40}, {"speed_mps", 12}}},
       {"planning", {{"planner", "astar"}, {"resolution_m", 10}}},
       {"mission", {{"start", {-45, -45, 20}}, {"goal", {45, -45, 20}}, {"departure", kNoon}}}});
}

int code_of(const json& r) {
  return r.is_object() && r.contains("error") ? r["error"]["code"].get<int>() : 0;
}
std::string message_of(const json& r) {
  return r.is_object() && r.contains("error") ? r["error"]["message"].get<std::string>() : "";
}
/// A good box shadow volume reply (hand volume checked in test_methods.cpp).
bool is_box_volume(const json& r) {
  return r.is_object() && r.contains("result") && r["result"]["status"] == "ok" &&
         r["result"]["valid"] == true && r["result"]["building_id"] == "box";
}

bool eventually(const std::function<bool()>& condition) {
  for (int i = 0; i < 500; ++i) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

TEST(SlowRequests, TinyTimeLimitAnswersTheLimitErrorAndTheConnectionStaysUsable) {
  SunGatedEnv env;
  SlowServer s(env, with_limit(1e-6));
  for (int which = 0; which < 2; ++which) {
    LineClient c = which == 0 ? LineClient(s.port) : LineClient(s.socket);
    // No computation finishes within a microsecond of being read (a thread hand-off alone
    // takes longer), so both slow methods must give the time-limit error.
    json r = c.call(shadow_volume(1));
    EXPECT_EQ(r["id"], 1);
    EXPECT_EQ(code_of(r), ec::kTimeLimit) << r.dump().substr(0, 300);
    EXPECT_NE(message_of(r).find("shadow_volume"), std::string::npos) << r;
    EXPECT_NE(message_of(r).find("1e-06 s"), std::string::npos) << r;
    r = c.call(plan_request(2));
    EXPECT_EQ(r["id"], 2);
    EXPECT_EQ(code_of(r), ec::kTimeLimit) << r.dump().substr(0, 300);
    EXPECT_NE(message_of(r).find("plan"), std::string::npos) << r;
    // solar_power's batch form is slow too (it polls the limit between poses); one pose is not.
    r = c.call(
        req(6, "solar_power", {{"poses", {{{"position", {-40, -40, 5}}}}}, {"time", kNoon}}));
    EXPECT_EQ(code_of(r), ec::kTimeLimit) << r;
    EXPECT_NE(message_of(r).find("solar_power"), std::string::npos) << r;
    r = c.call(req(7, "solar_power", {{"pose", {{"position", {-40, -40, 5}}}}, {"time", kNoon}}));
    EXPECT_GT(r["result"]["power_w"].get<double>(), 0.0) << r;  // lit, sun high: P > 0
    // Fast methods have no such limit and the same connection answers them.
    r = c.call(sunlit_shaded(3));
    EXPECT_EQ(r["id"], 3);
    EXPECT_EQ(r["result"]["sunlit"], false) << r;
    r = c.call(sunlit_lit(4));
    EXPECT_EQ(r["result"]["sunlit"], true) << r;
    // hello reports the limit.
    r = c.call(req(5, "hello", json::object()));
    EXPECT_EQ(r["result"]["limits"]["max_request_time_s"].get<double>(), 1e-6);
  }
}

TEST(SlowRequests, DeadlineAnswersWhileTheWorkStillRunsAndTheLateResultIsDropped) {
  SunGatedEnv env;
  SlowServer s(env, with_limit(0.3));
  LineClient c(s.port);
  env.close_gate();
  c.send_json(shadow_volume(1));
  ASSERT_TRUE(env.wait_inside(1));
  json r = c.read_json();
  EXPECT_EQ(r["id"], 1);
  EXPECT_EQ(code_of(r), ec::kTimeLimit) << r;
  // The reply came while the work was still held at the gate (it never polls a stop flag
  // there): the server answered at the deadline, not when the work ended.
  EXPECT_EQ(env.inside(), 1);
  r = c.call(sunlit_shaded(2));
  EXPECT_EQ(r["id"], 2);
  EXPECT_EQ(r["result"]["sunlit"], false) << r;
  env.open_gate();
  ASSERT_TRUE(env.wait_inside(0));
  // The late shadow volume is never sent: the next reply is the next request's.
  r = c.call(req(3, "occupied", {{"point", {15, 15, 10}}}));
  EXPECT_EQ(r["id"], 3);
  EXPECT_EQ(r["result"]["occupied"], true) << r.dump().substr(0, 300);
}

TEST(SlowRequests, OtherConnectionsAreAnsweredWhileSlowRequestsOccupyTheWorkers) {
  SunGatedEnv env;
  ServerOptions o = with_limit(60);
  o.threads = 2;
  o.workers = 2;
  SlowServer s(env, o);
  env.close_gate();
  LineClient a(s.port, 30.0), b(s.socket, 30.0);
  a.send_json(shadow_volume(1));
  b.send_json(shadow_volume(2));
  ASSERT_TRUE(env.wait_inside(2));  // both workers are held
  // Before the change, each slow request held an I/O thread: with both held, nothing else
  // would be answered. Now the I/O threads are free.
  for (int i = 0; i < 3; ++i) {
    LineClient c = i % 2 ? LineClient(s.port) : LineClient(s.socket);
    json r = c.call(sunlit_shaded(10 + i));
    EXPECT_EQ(r["id"], 10 + i);
    EXPECT_EQ(r["result"]["sunlit"], false) << r;
    r = c.call(sunlit_lit(20 + i));
    EXPECT_EQ(r["result"]["sunlit"], true) << r;
  }
  EXPECT_EQ(env.inside(), 2);
  env.open_gate();
  json r = a.read_json();
  EXPECT_EQ(r["id"], 1);
  EXPECT_TRUE(is_box_volume(r)) << r.dump().substr(0, 300);
  r = b.read_json();
  EXPECT_EQ(r["id"], 2);
  EXPECT_TRUE(is_box_volume(r)) << r.dump().substr(0, 300);
}

TEST(SlowRequests, PipelinedSlowAndFastRequestsAreAnsweredInOrder) {
  SunGatedEnv env;
  SlowServer s(env, with_limit(60));
  LineClient c(s.port, 30.0);
  env.close_gate();
  // One write: slow, fast, fast, slow, fast.
  c.send(shadow_volume(1).dump() + "\n" + sunlit_shaded(2).dump() + "\n" +
         req(3, "occupied", {{"point", {15, 15, 10}}}).dump() + "\n" + shadow_volume(4).dump() +
         "\n" + sunlit_lit(5).dump() + "\n");
  ASSERT_TRUE(env.wait_inside(1));
  env.open_gate();
  json r = c.read_json();
  EXPECT_EQ(r["id"], 1);
  EXPECT_TRUE(is_box_volume(r)) << r.dump().substr(0, 300);
  r = c.read_json();
  EXPECT_EQ(r["id"], 2);
  EXPECT_EQ(r["result"]["sunlit"], false) << r;
  r = c.read_json();
  EXPECT_EQ(r["id"], 3);
  EXPECT_EQ(r["result"]["occupied"], true) << r;
  r = c.read_json();
  EXPECT_EQ(r["id"], 4);
  EXPECT_TRUE(is_box_volume(r)) << r.dump().substr(0, 300);
  r = c.read_json();
  EXPECT_EQ(r["id"], 5);
  EXPECT_EQ(r["result"]["sunlit"], true) << r;
}

TEST(SlowRequests, ClientLeavingDuringItsSlowRequestHarmsNobody) {
  SunGatedEnv env;
  SlowServer s(env, with_limit(0.3));
  env.close_gate();
  {
    // Leaves before the deadline: the server learns it when it writes the answer.
    LineClient gone(s.port);
    gone.send_json(shadow_volume(1));
    ASSERT_TRUE(env.wait_inside(1));
    gone.close();
  }
  {
    // Leaves after the time-limit reply, while the work still runs: the connection object
    // is destroyed before the worker delivers its (late) result.
    LineClient gone(s.socket);
    gone.send_json(shadow_volume(2));
    ASSERT_TRUE(env.wait_inside(2));
    EXPECT_EQ(code_of(gone.read_json()), ec::kTimeLimit);
    gone.close();
  }
  ASSERT_TRUE(eventually([&] { return s.server->connections() == 0; }));
  env.open_gate();
  ASSERT_TRUE(env.wait_inside(0));
  LineClient c(s.port);
  json r = c.call(sunlit_shaded(3));
  EXPECT_EQ(r["id"], 3);
  EXPECT_EQ(r["result"]["sunlit"], false) << r;
  r = c.call(req(4, "hello", json::object()));
  EXPECT_EQ(r["result"]["server"], "helio");
  c.close();
  EXPECT_TRUE(eventually([&] { return s.server->connections() == 0; }));
}

TEST(SlowRequests, AFullQueueAnswersBusyAtOnce) {
  SunGatedEnv env;
  ServerOptions o = with_limit(60);
  o.workers = 1;
  o.limits.max_queued_jobs = 1;
  SlowServer s(env, o);
  env.close_gate();
  LineClient running(s.port, 30.0), queued(s.socket, 30.0), refused(s.port, 30.0);
  running.send_json(shadow_volume(1));
  ASSERT_TRUE(env.wait_inside(1));  // the only worker is held
  queued.send_json(shadow_volume(2));
  ASSERT_TRUE(eventually([&] { return s.server->queued_jobs() == 1; }));
  // The queue is full: an answer at once, while the gate is still closed.
  json r = refused.call(shadow_volume(3));
  EXPECT_EQ(r["id"], 3);
  EXPECT_EQ(code_of(r), ec::kBusy) << r;
  EXPECT_NE(message_of(r).find("busy"), std::string::npos) << r;
  const json mission = {
      {"start", {-45, -45, 20}}, {"goal", {45, -45, 20}}, {"departure", "2024-06-21T11:00:00Z"}};
  r = refused.call(req(4, "plan", {{"mission", mission}}));  // plan is a slow method too
  EXPECT_EQ(code_of(r), ec::kBusy) << r;
  // Parameters are validated when the request is read: an invalid one is answered at once,
  // without a worker, also while the queue is full.
  r = refused.call(req(4, "plan", json::object()));
  EXPECT_EQ(code_of(r), ec::kInvalidParams) << r;
  r = refused.call(sunlit_lit(5));  // the connection stays usable
  EXPECT_EQ(r["result"]["sunlit"], true) << r;
  EXPECT_EQ(env.inside(), 1);
  env.open_gate();
  r = running.read_json();
  EXPECT_EQ(r["id"], 1);
  EXPECT_TRUE(is_box_volume(r)) << r.dump().substr(0, 300);
  r = queued.read_json();
  EXPECT_EQ(r["id"], 2);
  EXPECT_TRUE(is_box_volume(r)) << r.dump().substr(0, 300);
  r = refused.call(shadow_volume(6));  // room again
  EXPECT_TRUE(is_box_volume(r)) << r.dump().substr(0, 300);
}

TEST(SlowRequests, StopAnswersTheSlowRequestInFlightThenEnds) {
  SunGatedEnv env;
  ServerOptions o = with_limit(60);
  o.threads = 2;
  o.workers = 1;
  StoppableServer stoppable(env, o);
  Server& server = stoppable.server;
  LineClient busy(stoppable.port, 30.0);
  env.close_gate();
  busy.send_json(shadow_volume(1));
  ASSERT_TRUE(env.wait_inside(1));
  server.stop();
  env.open_gate();
  const json r = busy.read_json();
  EXPECT_EQ(r["id"], 1);
  EXPECT_TRUE(is_box_volume(r)) << r.dump().substr(0, 300);
  EXPECT_TRUE(busy.closed_by_peer());
  server.wait();
  EXPECT_EQ(server.connections(), 0u);
}

TEST(SlowRequests, StopCutsASlowRequestPastTheDrainTimeout) {
  SunGatedEnv env;
  ServerOptions o = with_limit(60);
  o.workers = 1;
  o.drain_timeout_s = 0.2;
  StoppableServer stoppable(env, o);
  Server& server = stoppable.server;
  LineClient busy(stoppable.port, 30.0);
  env.close_gate();
  busy.send_json(shadow_volume(1));
  ASSERT_TRUE(env.wait_inside(1));
  server.stop();
  // Cut at the drain deadline, without an answer, while the work is still held.
  EXPECT_FALSE(busy.read_line().has_value());
  EXPECT_EQ(env.inside(), 1);
  EXPECT_TRUE(eventually([&] { return server.connections() == 0; }));
  env.open_gate();  // the worker ends with its (discarded) result
  server.wait();
}

TEST(SlowRequests, TheLimitMustBePositive) {
  BoxEnv env;
  for (const double bad : {0.0, -1.0, std::numeric_limits<double>::quiet_NaN()}) {
    EXPECT_THROW({ Server server(env, with_limit(bad)); }, RangeError) << bad;
  }
  EXPECT_NO_THROW({ Server server(env, with_limit(std::numeric_limits<double>::infinity())); });
}

TEST(SlowRequests, DispatcherHandleAppliesTheLimitInProcess) {
  // Without a server (helio query BUNDLE), handle() runs a slow call inline under the limit.
  BoxEnv env;
  Limits tiny;
  tiny.max_request_time_s = 1e-6;
  CityServices cs;
  cs.bundle = test::box_city();
  const Dispatcher d(env, std::nullopt, tiny, {}, cs);
  Dispatcher::Session session;
  json r = json::parse(d.handle(shadow_volume(1).dump(), session).reply);
  EXPECT_EQ(code_of(r), ec::kTimeLimit) << r;
  Limits none;
  none.max_request_time_s = std::numeric_limits<double>::infinity();
  const Dispatcher unlimited(env, std::nullopt, none, {}, cs);
  r = json::parse(unlimited.handle(shadow_volume(2).dump(), session).reply);
  EXPECT_TRUE(is_box_volume(r)) << r.dump().substr(0, 300);
  // prepare() hands slow methods back undone, answers the others.
  Dispatcher::Prepared p = unlimited.prepare(shadow_volume(3).dump(), session);
  ASSERT_TRUE(p.slow);
  EXPECT_EQ(Dispatcher::method_of(*p.slow), "shadow_volume");
  p = unlimited.prepare(sunlit_lit(4).dump(), session);
  EXPECT_FALSE(p.slow);
  EXPECT_EQ(json::parse(p.outcome.reply)["result"]["sunlit"], true);
  // A budget cancelled by the server gives the time-limit reply without running.
  std::atomic<bool> cancelled{true};
  p = unlimited.prepare(shadow_volume(5).dump(), session);
  ASSERT_TRUE(p.slow);
  r = json::parse(unlimited.run(*p.slow, RequestBudget::from_now(60, &cancelled)).reply);
  EXPECT_EQ(code_of(r), ec::kTimeLimit) << r;
  EXPECT_EQ(r["id"], 5);
}

// Before the clearance map exists, a clearance request would wait for it (tens of seconds on a
// city): it then goes to a worker, so even the only I/O thread keeps answering others. The
// server learns that through CityServices::clearance_ready (the Environment does not say).
TEST(SlowRequests, ClearanceWaitingForItsMapRunsOffTheIoThread) {
  SunGatedEnv env;
  env.clearance_unready();
  ServerOptions o = with_limit(60);
  o.threads = 1;
  o.workers = 1;
  SlowServer s(env, o, [&env] { return env.clearance_ready(); });
  LineClient waiting(s.port, 30.0), other(s.port, 30.0);
  env.close_gate();
  const Eigen::Vector3d p(0, 0, 10);
  waiting.send_json(req(1, "clearance", {{"point", {p.x(), p.y(), p.z()}}}));
  ASSERT_TRUE(env.wait_inside(1));  // held "building the map", on the worker
  json r = other.call(sunlit_shaded(2));
  EXPECT_EQ(r["id"], 2);
  EXPECT_EQ(r["result"]["sunlit"], false) << r;
  // Answered while the clearance was still held: on the I/O thread it would only have come
  // once the gate gave up (after 20 s).
  EXPECT_EQ(env.inside(), 1);
  env.open_gate();
  r = waiting.read_json();
  EXPECT_EQ(r["id"], 1);
  // BoxEnv's analytic clearance (a second, independent evaluation of the same formula).
  EXPECT_EQ(r["result"]["clearance_m"].get<double>(), env.box().clearance(p)) << r;
  EXPECT_TRUE(env.clearance_ready());
  r = waiting.call(req(3, "clearance", {{"point", {p.x(), p.y(), p.z()}}}));
  EXPECT_EQ(r["result"]["clearance_m"].get<double>(), env.box().clearance(p)) << r;
}

}  // namespace
}  // namespace helio::server
