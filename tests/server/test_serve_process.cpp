// `helio serve` end to end as a subprocess (HELIO_CLI_PATH) over a bundle made with `helio
// import`: the token file (a wrong token refused and the connection closed, the right one
// accepted), the default listen address (127.0.0.1:7531, loopback only), a non-loopback
// address refused without a token, and SIGTERM (exit status 0, socket file removed).
#include "line_client.hpp"
#include "support/cli.hpp"
#include "support/files.hpp"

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

/// A `helio` child process with its stdout on a pipe (read line by line with a timeout) and
/// its stderr in a file. Killed (SIGKILL) if still running at destruction.
class Child {
 public:
  Child(const std::vector<std::string>& args, const fs::path& stderr_file) {
    int out[2];
    if (::pipe(out) != 0) throw std::runtime_error("pipe failed");
    pid_ = ::fork();
    if (pid_ == 0) {
      ::dup2(out[1], 1);
      const int err = ::open(stderr_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
      ::dup2(err, 2);
      ::close(out[0]);
      std::vector<char*> argv{const_cast<char*>(HELIO_CLI_PATH)};
      for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      ::execv(HELIO_CLI_PATH, argv.data());
      ::_exit(127);
    }
    ::close(out[1]);
    out_ = out[0];
  }
  ~Child() {
    if (pid_ > 0 && !exited_) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
    ::close(out_);
  }
  /// The next stdout line within `timeout_s`, or nullopt (end of output or timeout).
  std::optional<std::string> line(double timeout_s = 30.0) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    for (;;) {
      if (const auto nl = buf_.find('\n'); nl != std::string::npos) {
        std::string l = buf_.substr(0, nl);
        buf_.erase(0, nl + 1);
        return l;
      }
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
          until - std::chrono::steady_clock::now());
      if (left.count() <= 0) return std::nullopt;
      pollfd p{out_, POLLIN, 0};
      if (::poll(&p, 1, static_cast<int>(left.count())) <= 0) return std::nullopt;
      char chunk[512];
      const ssize_t n = ::read(out_, chunk, sizeof chunk);
      if (n <= 0) return std::nullopt;
      buf_.append(chunk, static_cast<std::size_t>(n));
    }
  }
  void signal(int sig) { ::kill(pid_, sig); }
  /// Exit status after waiting at most `timeout_s`; -1 when it did not exit normally in time.
  int wait(double timeout_s = 30.0) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    int status = 0;
    while (std::chrono::steady_clock::now() < until) {
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        exited_ = true;
        return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return -1;
  }

 private:
  pid_t pid_ = -1;
  int out_ = -1;
  std::string buf_;
  bool exited_ = false;
};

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
