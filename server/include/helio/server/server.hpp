// The environment server: serves any shadow::Environment over TCP and Unix sockets with the
// protocol of protocol.hpp (docs/protocol.md). Asio stays inside server.cpp.
#pragma once

#include "helio/server/protocol.hpp"
#include "helio/shadow/environment.hpp"

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

namespace helio::server {

struct ServerOptions {
  Limits limits;
  std::string token;     ///< Non-empty: clients must send it in `hello` first.
  unsigned threads = 0;  ///< I/O threads; 0 = hardware concurrency (at least 1).
  /// Worker threads for slow requests (MethodSpec::cost in methods.hpp: plan, shadow_volume, ...),
  /// which never run on the I/O threads; 0 = hardware concurrency (at least 1).
  unsigned workers = 0;
  /// stop(): connections still busy after this are cut and their slow requests cancelled, s.
  double drain_timeout_s = 10.0;
};

/// Life cycle: construct, listen_*(), start(), then stop() (or a signal, see
/// stop_on_signals) and wait(). Requests of one connection are answered in order; many
/// connections are served at once by `threads` I/O threads. A slow request (plan,
/// shadow_volume) goes to a bounded queue served by `workers` threads; its connection reads
/// no further request until it is answered, by its result or, once
/// Limits::max_request_time_s has passed since it was read, by a kTimeLimit error (the work
/// is cancelled cooperatively and a late result is discarded). A full queue answers kBusy.
class Server {
 public:
  /// `env` must outlive the server and be safe to query from several threads.
  Server(const shadow::Environment& env, ServerOptions options,
         std::optional<BundleInfo> bundle = std::nullopt, CityServices services = {});
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  /// Listens on host:port (port 0 picks a free one); returns the bound port. A host that is
  /// not a loopback address is refused (helio::RangeError) unless a token is configured.
  std::uint16_t listen_tcp(const std::string& host, std::uint16_t port);
  /// Listens on a Unix socket created with mode 0600. A stale socket file (nobody listening)
  /// is replaced; any other existing file is an InputError. Call before start().
  void listen_unix(const std::filesystem::path& path);
  /// SIGINT and SIGTERM call stop(). Call before start().
  void stop_on_signals();

  /// Starts the I/O threads and returns.
  void start();
  /// Graceful stop, callable from any thread: no new connections; requests already read are
  /// answered (slow ones within their time limit), then connections close. Connections
  /// still busy after drain_timeout_s are cut and their slow requests cancelled. Idempotent.
  void stop();
  /// Blocks until the server has stopped and its I/O threads have ended, then until the
  /// workers have ended (a worker ends when its request has seen the cancellation, see
  /// RequestBudget), but not past a second after the drain deadline. Returns false when a
  /// worker is still inside a step that does not poll: the destructor then waits for it,
  /// and a process that is exiting anyway may exit without waiting (helio serve does).
  bool wait();

  /// Open connections now (for tests and logs).
  std::size_t connections() const;
  /// Slow requests waiting for a worker now (not those running; for tests and logs).
  std::size_t queued_jobs() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace helio::server
