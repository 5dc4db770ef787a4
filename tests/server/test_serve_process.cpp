// `helio serve` end to end as a subprocess (HELIO_CLI_PATH) over a bundle made with `helio
// import`: the token file (a wrong token refused and the connection closed, the right one
// accepted), the default listen address (127.0.0.1:7531, loopback only), a non-loopback
// address refused without a token, and SIGTERM (exit status 0, socket file removed).
#include "line_client.hpp"
#include "support/cli.hpp"
#include "support/files.hpp"
#include "support/process.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <arpa/inet.h>
#include <fcntl.h>
#include <ifaddrs.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <thread>
#include <vector>

namespace {

namespace fs = std::filesystem;
using helio::server::test::LineClient;
using helio::test::read_file;
using nlohmann::json;

constexpr int kDefaultPort = 7531;  // docs/protocol.md, "Security and limits"
constexpr int kUnauthorized = -32001;

using Child = helio::test::HelioProcess;

/// The port of a "listening tcp HOST:PORT" line, or -1.
int port_of(const std::optional<std::string>& l, const std::string& host) {
  const std::string prefix = "listening tcp " + host + ":";
  if (!l || l->rfind(prefix, 0) != 0) return -1;
  return std::stoi(l->substr(prefix.size()));
}

/// A box bundle made by `helio import` once for the suite.
class ServeProcess : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = helio::test::make_temp_dir("helio_serve_process_");
    helio::test::write_box_obj(dir_ / "box.obj");
    const auto import = helio::test::run_cli("import " + (dir_ / "box.obj").string() +
                                             " --crs LOCAL --origin 52.5,13.4,30 --resolution 1 "
                                             "--out " +
                                             (dir_ / "bundle").string());
    ASSERT_EQ(import.exit_code, 0) << import.output;
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  static std::string bundle() { return (dir_ / "bundle").string(); }
  static fs::path dir_;
};
fs::path ServeProcess::dir_;

TEST_F(ServeProcess, TokenFileRefusesAWrongTokenAndAcceptsTheRightOne) {
  const std::string token = "s3cret-token-of-24-chars";
  std::ofstream(dir_ / "token") << token << "\n";
  Child serve({"serve", bundle(), "--listen", "127.0.0.1:0", "--token-file",
               (dir_ / "token").string(), "--no-warm"},
              dir_ / "serve.err");
  const int port = port_of(serve.line(), "127.0.0.1");
  ASSERT_GT(port, 0) << read_file(dir_ / "serve.err");
  {
    LineClient c(static_cast<unsigned short>(port));
    const json r = c.call({{"id", 1}, {"method", "hello"}, {"params", {{"token", token + "x"}}}});
    EXPECT_EQ(r["error"]["code"], kUnauthorized) << r.dump();
    EXPECT_TRUE(c.closed_by_peer());
  }
  {
    LineClient c(static_cast<unsigned short>(port));
    const json r = c.call({{"id", 1}, {"method", "occupied"}, {"params", {{"point", {5, 5, 5}}}}});
    EXPECT_EQ(r["error"]["code"], kUnauthorized) << "a method before hello: " << r.dump();
    EXPECT_TRUE(c.closed_by_peer());
  }
  LineClient c(static_cast<unsigned short>(port));
  json r = c.call({{"id", 1}, {"method", "hello"}, {"params", {{"token", token}}}});
  ASSERT_TRUE(r.contains("result")) << r.dump();
  EXPECT_TRUE(r["result"]["authenticated"].get<bool>());
  r = c.call(
      {{"id", 2}, {"method", "occupied"}, {"params", {{"point", {5, 5, 5}}}}});  // inside the box
  EXPECT_EQ(r["result"]["occupied"], true) << r.dump();
  serve.signal(SIGTERM);
  EXPECT_EQ(serve.wait(), 0);
}

TEST_F(ServeProcess, ATokenFileWithAShortTokenIsRefused) {
  std::ofstream(dir_ / "short") << "tooshort\n";
  Child serve({"serve", bundle(), "--listen", "127.0.0.1:0", "--token-file",
               (dir_ / "short").string(), "--no-warm"},
              dir_ / "short.err");
  EXPECT_EQ(serve.wait(), 2);
  EXPECT_NE(read_file(dir_ / "short.err").find("at least 16 characters"), std::string::npos)
      << read_file(dir_ / "short.err");
}

TEST_F(ServeProcess, ANonLoopbackAddressWithoutATokenIsRefused) {
  Child serve({"serve", bundle(), "--listen", "0.0.0.0:0", "--no-warm"}, dir_ / "any.err");
  EXPECT_EQ(serve.wait(), 2);
  EXPECT_NE(read_file(dir_ / "any.err").find("not a loopback address"), std::string::npos)
      << read_file(dir_ / "any.err");
}

/// An IPv4 address of this machine that is not loopback, if it has one.
std::optional<std::string> non_loopback_address() {
  ifaddrs* list = nullptr;
  if (::getifaddrs(&list) != 0) return std::nullopt;
  std::optional<std::string> found;
  for (ifaddrs* a = list; a && !found; a = a->ifa_next) {
    if (!a->ifa_addr || a->ifa_addr->sa_family != AF_INET) continue;
    const auto* in = reinterpret_cast<const sockaddr_in*>(a->ifa_addr);
    if ((ntohl(in->sin_addr.s_addr) >> 24) == 127) continue;
    char text[INET_ADDRSTRLEN];
    if (::inet_ntop(AF_INET, &in->sin_addr, text, sizeof text)) found = text;
  }
  ::freeifaddrs(list);
  return found;
}

/// Does a TCP connection to address:port succeed?
bool connects(const std::string& address, int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_port = htons(static_cast<std::uint16_t>(port));
  ::inet_pton(AF_INET, address.c_str(), &sa.sin_addr);
  const bool ok = ::connect(fd, reinterpret_cast<const sockaddr*>(&sa), sizeof sa) == 0;
  ::close(fd);
  return ok;
}

TEST_F(ServeProcess, DefaultListenAddressIsLoopbackPort7531Only) {
  if (connects("127.0.0.1", kDefaultPort))
    GTEST_SKIP() << "port " << kDefaultPort << " is taken by another process on this machine";
  Child serve({"serve", bundle(), "--no-warm"}, dir_ / "default.err");
  EXPECT_EQ(port_of(serve.line(), "127.0.0.1"), kDefaultPort) << read_file(dir_ / "default.err");
  LineClient c(static_cast<unsigned short>(kDefaultPort));
  EXPECT_TRUE(c.call({{"id", 1}, {"method", "hello"}}).contains("result"));
  // Another address of this machine reaches no listener on that port.
  const auto other = non_loopback_address();
  ASSERT_TRUE(other.has_value()) << "this test needs a non-loopback IPv4 interface";
  EXPECT_FALSE(connects(*other, kDefaultPort)) << *other;
  EXPECT_FALSE(serve.line(0.2).has_value()) << "a second listener was reported";
  serve.signal(SIGTERM);
  EXPECT_EQ(serve.wait(), 0);
}

TEST_F(ServeProcess, SigtermExitsZeroAndRemovesTheSocketFile) {
  const fs::path sock = dir_ / "serve.sock";
  Child serve({"serve", bundle(), "--socket", sock.string(), "--no-warm"}, dir_ / "sigterm.err");
  ASSERT_EQ(serve.line(), "listening unix " + sock.string()) << read_file(dir_ / "sigterm.err");
  ASSERT_TRUE(fs::is_socket(fs::symlink_status(sock)));
  {
    LineClient c(sock.string());
    EXPECT_TRUE(c.call({{"id", 1}, {"method", "info"}}).contains("result"));
  }
  serve.signal(SIGTERM);
  EXPECT_EQ(serve.wait(), 0) << read_file(dir_ / "sigterm.err");
  EXPECT_FALSE(fs::exists(fs::symlink_status(sock))) << "the socket file is left behind";
}

}  // namespace
