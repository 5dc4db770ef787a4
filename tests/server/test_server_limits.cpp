// Server limits over real sockets: a stale Unix socket file is replaced while a live server's
// socket and a regular file are refused; the plan lattice limit; and back-pressure: a client
// that pipelines requests without reading its replies is not read from any further, so the
// server holds a bounded amount for it, while other clients are answered meanwhile.
#include "box_env.hpp"
#include "line_client.hpp"
#include "running_server.hpp"
#include "support/files.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/server/protocol.hpp"
#include "helio/server/server.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

namespace helio::server {
namespace {

using nlohmann::json;
using test::BoxEnv;
using test::ForwardingBoxEnv;
using test::LineClient;
namespace fs = std::filesystem;

fs::path temp_dir() { return helio::test::make_temp_dir("helio-limits-"); }

/// A process binds a Unix socket at `path` and exits without removing it.
void leave_stale_socket(const fs::path& path) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un sa{};
    sa.sun_family = AF_UNIX;
    std::strncpy(sa.sun_path, path.c_str(), sizeof sa.sun_path - 1);
    const bool ok =
        ::bind(fd, reinterpret_cast<const sockaddr*>(&sa), sizeof sa) == 0 && ::listen(fd, 1) == 0;
    ::_exit(ok ? 0 : 1);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
}

std::string message_of_listen(Server& s, const fs::path& path) {
  try {
    s.listen_unix(path);
  } catch (const InputError& e) {
    return e.what();
  }
  return {};
}

TEST(ServerLimits, AStaleSocketFileIsReplacedALiveOneAndARegularFileAreRefused) {
  BoxEnv env;
  const fs::path dir = temp_dir();
  // Stale: left by a process that has exited; nobody listens. Replaced and served.
  const fs::path stale = dir / "stale.sock";
  leave_stale_socket(stale);
  ASSERT_TRUE(fs::is_socket(fs::symlink_status(stale)));
  {
    Server s(env, ServerOptions{});
    s.listen_unix(stale);
    s.start();
    LineClient c(stale.string());
    EXPECT_TRUE(c.call({{"id", 1}, {"method", "info"}}).contains("result"));
    s.stop();
    s.wait();
  }
  // Live: another server listens there. Refused, and that server keeps serving.
  test::RunningServer live(env);
  {
    Server s(env, ServerOptions{});
    const std::string m = message_of_listen(s, live.socket);
    EXPECT_NE(m.find("another server is listening there"), std::string::npos) << m;
    EXPECT_NE(m.find(live.socket), std::string::npos) << "the message names the path: " << m;
  }
  LineClient c(live.socket);
  EXPECT_TRUE(c.call({{"id", 1}, {"method", "info"}}).contains("result"));
  // A regular file: refused and left as it was.
  const fs::path file = dir / "notes.txt";
  std::ofstream(file) << "keep me\n";
  {
    Server s(env, ServerOptions{});
    const std::string m = message_of_listen(s, file);
    EXPECT_NE(m.find("exists and is not a socket"), std::string::npos) << m;
  }
  std::ifstream in(file);
  std::string kept;
  std::getline(in, kept);
  EXPECT_EQ(kept, "keep me");
  fs::remove_all(dir);
}

json plan_request(double resolution_m) {
  return {{"id", 1},
          {"method", "plan"},
          {"params",
           {{"vehicle", {{"z_min_m", 20}, {"z_max_m", 40}}},
            {"planning", {{"planner", "astar"}, {"resolution_m", resolution_m}}},
            {"mission",
             {{"start", {-45, -45, 20}},
              {"goal", {45, -45, 20}},
              {"departure", "2024-06-21T11:00:00Z"}}}}}};
}

TEST(ServerLimits, APlanOverTheNodeLimitIsRefusedWithInvalidParams) {
  // BoxEnv's map is 100 x 100 x 60 m; the band 20..40 m at 10 m gives 11 x 11 x 3 = 363
  // lattice nodes.
  BoxEnv env;
  for (const std::size_t limit : {362, 363}) {
    ServerOptions o;
    o.limits.max_plan_nodes = limit;
    test::RunningServer s(env, o);
    LineClient c(s.port, 30.0);
    const json r = c.call(plan_request(10.0));
    if (limit < 363) {
      ASSERT_TRUE(r.contains("error")) << r.dump().substr(0, 300);
      EXPECT_EQ(r["error"]["code"], error_code::kInvalidParams);
      const std::string m = r["error"]["message"];
      EXPECT_NE(m.find("params.planning.resolution_m"), std::string::npos) << m;
      EXPECT_NE(m.find("363"), std::string::npos) << m;
      EXPECT_NE(m.find("362"), std::string::npos) << m;
    } else {
      ASSERT_TRUE(r.contains("result")) << r.dump().substr(0, 300);
      EXPECT_EQ(r["result"]["status"], "found");
    }
  }
  // The default limit (10 million) against a 5 cm lattice (2001 x 2001 x 401 nodes).
  test::RunningServer s(env);
  LineClient c(s.port, 30.0);
  const auto t0 = std::chrono::steady_clock::now();
  const json r = c.call(plan_request(0.05));
  EXPECT_EQ(r["error"]["code"], error_code::kInvalidParams) << r.dump().substr(0, 300);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(2))
      << "refused before allocating";
}

/// BoxEnv that counts occupied() calls: how many requests the server has worked on.
class CountingEnv final : public ForwardingBoxEnv {
 public:
  shadow::Occupancy occupancy(const Eigen::Vector3d& p) const override {
    calls.fetch_add(1, std::memory_order_relaxed);
    return box_.occupancy(p);
  }
  mutable std::atomic<long> calls{0};
};

/// Sends copies of `request` on the non-blocking socket `fd` until the peer has taken no
/// byte for half a second (or `max_requests` are sent); returns the whole requests sent.
long send_until_stalled(int fd, const std::string& request, long max_requests) {
  std::string block;
  for (int i = 0; i < 1000; ++i) block += request;
  long sent_bytes = 0;
  auto last_progress = std::chrono::steady_clock::now();
  while (sent_bytes < max_requests * long(request.size()) &&
         std::chrono::steady_clock::now() - last_progress < std::chrono::milliseconds(500)) {
    const std::size_t at = static_cast<std::size_t>(sent_bytes) % block.size();
    const ssize_t n = ::send(fd, block.data() + at, block.size() - at, MSG_NOSIGNAL);
    if (n > 0) {
      sent_bytes += n;
      last_progress = std::chrono::steady_clock::now();
    } else {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }
  return sent_bytes / long(request.size());
}

/// Reads `count` replies of `reply`'s length from the blocking socket `fd` (10 s timeout);
/// returns how many equal `reply`.
long read_replies(int fd, const std::string& reply, long count) {
  timeval tv{10, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  std::string buf;
  long equal = 0;
  char chunk[65536];
  for (long read = 0; read < count;) {
    const ssize_t n = ::recv(fd, chunk, sizeof chunk, 0);
    if (n <= 0) break;
    buf.append(chunk, static_cast<std::size_t>(n));
    std::size_t at = 0;
    for (; at + reply.size() <= buf.size() && read < count; at += reply.size(), ++read)
      equal += buf.compare(at, reply.size(), reply) == 0;
    buf.erase(0, at);
  }
  return equal;
}

TEST(ServerLimits, AClientThatDoesNotReadIsNotReadFromAndOthersAreServed) {
  CountingEnv env;
  test::RunningServer s(env);
  // The slow reader: a Unix socket with a non-blocking sender that pipelines requests
  // (fixed length, so bytes count requests) and never reads.
  const std::string request = R"({"id":7,"method":"occupied","params":{"point":[0,0,45]}})"
                              "\n";
  const std::string reply = R"({"id":7,"jsonrpc":"2.0","result":{"occupied":false}})"
                            "\n";
  const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un sa{};
  sa.sun_family = AF_UNIX;
  std::strncpy(sa.sun_path, s.socket.c_str(), sizeof sa.sun_path - 1);
  ASSERT_EQ(::connect(fd, reinterpret_cast<const sockaddr*>(&sa), sizeof sa), 0);
  ::fcntl(fd, F_SETFL, O_NONBLOCK);
  constexpr long kTotal = 2'000'000;  // 116 MB of requests if the server took them all
  const long sent = send_until_stalled(fd, request, kTotal);
  EXPECT_LT(sent, kTotal) << "the server kept reading from a client that does not read";
  // The server stopped working on that client: the count of answered requests stands still
  // and stays below what was sent (the rest waits in the kernel's socket buffers).
  const long worked = env.calls.load();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_EQ(env.calls.load(), worked);
  EXPECT_LT(worked, sent);
  // What the server holds for it: at most one read (64 KiB) of requests beyond what the
  // kernel buffers hold, so the replies it has made are bounded by the kernel's buffers
  // plus those. Unix-socket buffers here are at most a few hundred KiB.
  int rcvbuf = 0;
  socklen_t len = sizeof rcvbuf;
  ::getsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, &len);
  constexpr long kReadChunk = 65536;
  const long bound =
      (2L * rcvbuf + 4L * kReadChunk) / long(reply.size()) + kReadChunk / long(request.size());
  std::printf("slow reader: %ld requests sent, %ld answered by the server, bound %ld\n", sent,
              worked, bound);
  EXPECT_LT(worked, bound) << "replies made for the slow reader: " << worked << ", receive buffer "
                           << rcvbuf;
  // Another client is answered meanwhile, promptly.
  {
    LineClient other(s.port, 2.0);
    const auto t0 = std::chrono::steady_clock::now();
    const json r =
        other.call({{"id", 1}, {"method", "occupied"}, {"params", {{"point", {15, 15, 10}}}}});
    EXPECT_EQ(r["result"]["occupied"], true) << r.dump();
    EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(1));
  }
  // The slow reader reads at last: every request it sent is answered, in order.
  ::fcntl(fd, F_SETFL, 0);
  EXPECT_EQ(read_replies(fd, reply, sent), sent);
  ::close(fd);
}

}  // namespace
}  // namespace helio::server
