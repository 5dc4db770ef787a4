// A helio::server::Server running for one test: on 127.0.0.1 at a free port and on a Unix
// socket in a fresh temporary directory; stopped, drained and cleaned up on destruction.
#pragma once

#include "helio/server/server.hpp"
#include "support/files.hpp"

#include <filesystem>
#include <memory>
#include <string>

namespace helio::server::test {

struct RunningServer {
  /// Two I/O threads unless `options` says otherwise; `services` gives the city mesh for
  /// raycast, shadow_volume and geographic plans.
  explicit RunningServer(const shadow::Environment& env, ServerOptions options = {},
                         CityServices services = {}) {
    if (options.threads == 0) options.threads = 2;
    server = std::make_unique<Server>(env, options, std::nullopt, std::move(services));
    port = server->listen_tcp("127.0.0.1", 0);
    dir = helio::test::make_temp_dir("helio-test-");
    socket = (dir / "helio.sock").string();
    server->listen_unix(socket);
    server->start();
  }
  ~RunningServer() {
    server->stop();
    server->wait();
    server.reset();
    std::filesystem::remove_all(dir);
  }
  RunningServer(const RunningServer&) = delete;
  RunningServer& operator=(const RunningServer&) = delete;

  std::unique_ptr<Server> server;
  unsigned short port = 0;
  std::filesystem::path dir;
  std::string socket;
};

}  // namespace helio::server::test
