// `helio serve`: the environment server over a city bundle (docs/protocol.md).
#include "command_registry.hpp"

#include "helio/app/city_environment.hpp"
#include "helio/app/world.hpp"
#include "helio/mapping/city.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/server/server.hpp"

#include <atomic>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <thread>

namespace {

struct ServeOptions {
  std::string bundle;
  std::string atlas;
  std::vector<std::string> listen;
  std::string socket;
  std::string token_file;
  unsigned threads = 0;
  unsigned workers = 0;
  double drain_timeout_s = 10.0;
  helio::server::Limits limits;
  double clearance_max_m = helio::app::WorldUse{}.max_clearance_m;  // 20 m
  bool exact = false;
  bool no_warm = false;
  std::size_t max_open_tiles = helio::app::CityEnvironmentOptions{}.max_open_tiles;
};

/// "HOST:PORT" or "[V6]:PORT".
std::pair<std::string, std::uint16_t> split_host_port(const std::string& text) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos)
    throw helio::RangeError("--listen: '" + text + "' is not HOST:PORT");
  std::string host = text.substr(0, colon);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']')
    host = host.substr(1, host.size() - 2);
  const std::string port_text = text.substr(colon + 1);
  std::size_t used = 0;
  unsigned long port = 0;
  try {
    port = std::stoul(port_text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (port_text.empty() || used != port_text.size() || port > 65535)
    throw helio::RangeError("--listen: '" + text + "': port must be 0..65535");
  return {host, static_cast<std::uint16_t>(port)};
}

std::string read_token(const std::string& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw helio::InputError(file + ": cannot read the token file");
  std::stringstream ss;
  ss << in.rdbuf();
  std::string token = ss.str();
  while (!token.empty() && (token.back() == '\n' || token.back() == '\r' || token.back() == ' '))
    token.pop_back();
  if (token.size() < 16)
    throw helio::InputError(file + ": token must be at least 16 characters on the first line");
  return token;
}

int run_serve(const ServeOptions& o) {
  using namespace helio::server;
  ServerOptions so;
  so.limits = o.limits;
  so.threads = o.threads;
  so.workers = o.workers;
  so.drain_timeout_s = o.drain_timeout_s;
  if (!o.token_file.empty()) so.token = read_token(o.token_file);
  // The environment outlives the server (declared first, destroyed last).
  std::optional<helio::app::World> world;
  std::unique_ptr<helio::app::CityEnvironment> city_env;
  std::unique_ptr<Server> server;
  helio::app::WorldUse use;
  use.max_clearance_m = o.clearance_max_m;
  if (helio::mapping::is_city(o.bundle)) {
    // A city of tiles: tiles open on first use, at most --max-open-tiles at once.
    helio::app::CityEnvironmentOptions co;
    co.max_open_tiles = o.max_open_tiles;
    co.use = use;
    if (o.exact) co.shadow_mode = helio::shadow::ShadowMode::exact;
    std::cerr << "helio serve: city " << o.bundle << "\n";
    city_env = std::make_unique<helio::app::CityEnvironment>(o.bundle, o.atlas, co);
    CityServices services;
    services.from_wgs84 = [c = city_env.get()](const Eigen::Vector3d& g) {
      return c->from_wgs84(g);
    };
    // A tile's clearance map is built on its first clearance query: always on a worker.
    services.clearance_ready = [] { return false; };
    server = std::make_unique<Server>(*city_env, so, city_env->info(), services);
  } else {
    helio::app::WorldSource source;
    source.bundle = o.bundle;
    source.atlas = o.atlas;
    if (o.exact) source.shadow_mode = helio::shadow::ShadowMode::exact;
    std::cerr << "helio serve: loading " << o.bundle << "\n";
    world.emplace(helio::app::open_world(source, use));
    server = std::make_unique<Server>(*world->env, so, world->info, world->services());
  }
  std::vector<std::string> listen = o.listen;
  if (listen.empty() && o.socket.empty()) listen.push_back("127.0.0.1:7531");
  for (const auto& l : listen) {
    const auto [host, port] = split_host_port(l);
    const std::uint16_t bound = server->listen_tcp(host, port);
    std::cout << "listening tcp " << host << ":" << bound << std::endl;
  }
  if (!o.socket.empty()) {
    server->listen_unix(o.socket);
    std::cout << "listening unix " << o.socket << std::endl;
  }
  server->stop_on_signals();
  server->start();
  // The clearance map (a distance transform of the whole bundle, ~30 s for the Berlin tile
  // at 1 m) is built on first use; build it now, off the I/O threads, so that the first
  // clearance request does not wait that long. Queries meanwhile are answered; clearance
  // ones wait for it (std::call_once in LocalEnvironment).
  std::thread warm;
  std::atomic<bool> warm_done{false};
  if (!o.no_warm && world)
    warm = std::thread([&world, &warm_done] {
      try {
        (void)world->env->clearance(world->env->bounds().center());
        std::cerr << "helio serve: clearance map ready\n";
      } catch (const std::exception& e) {
        std::cerr << "helio serve: clearance map failed: " << e.what() << "\n";
      }
      warm_done = true;
    });
  const bool workers_done = server->wait();
  if (!workers_done || (warm.joinable() && !warm_done)) {
    // A slow request inside one long exact Boolean step (which cannot be interrupted), or
    // the clearance map still building: nothing is written by the server, so end the
    // process now rather than outwait the computation.
    std::cerr << "helio serve: stopped (abandoning work still running)" << std::endl;
    std::_Exit(0);
  }
  if (warm.joinable()) warm.join();
  std::cerr << "helio serve: stopped\n";
  return 0;
}

const helio::cli::RegisterCommand kRegisterServe{[](CLI::App& app) -> std::function<int()> {
  auto o = std::make_shared<ServeOptions>();
  auto* sub = app.add_subcommand(
      "serve",
      "Serve a city bundle's environment (occupancy, clearance, sun, shadows, power) "
      "over TCP or a Unix socket, newline-delimited JSON-RPC (docs/protocol.md)");
  sub->add_option("bundle", o->bundle,
                  "City bundle directory, or a city of tiles (from helio import --tile-size)")
      ->required();
  sub->add_option("--atlas", o->atlas,
                  "Shadow atlas of the bundle, or the ATLASDIR of a city (from helio atlas); "
                  "without it, sunlit uses exact ray tests");
  sub->add_option("--max-open-tiles", o->max_open_tiles,
                  "A city: most tiles open at once (default 8); the least recently used closes")
      ->check(CLI::PositiveNumber);
  sub->add_option("--listen", o->listen,
                  "TCP address HOST:PORT to listen on, repeatable (default 127.0.0.1:7531 when "
                  "no --socket; port 0 picks one). Non-loopback needs --token-file");
  sub->add_option("--socket", o->socket, "Unix socket path to listen on (created with mode 0600)");
  sub->add_option("--token-file", o->token_file,
                  "File whose first line is the token clients must send in hello (>= 16 chars)");
  sub->add_option("--threads", o->threads, "I/O threads (default: number of cores)");
  sub->add_option("--workers", o->workers,
                  "Worker threads for slow requests (plan, shadow_volume, solar_power with poses), "
                  "which never run on "
                  "the I/O threads (default: number of cores)");
  sub->add_option("--max-queued-jobs", o->limits.max_queued_jobs,
                  "Most slow requests waiting for a worker (default 64); more get a busy error "
                  "(-32004) at once");
  sub->add_option("--request-time-limit", o->limits.max_request_time_s,
                  "Time limit of a slow request (plan, shadow_volume, solar_power with poses) "
                  "from its arrival to its "
                  "reply, seconds (default 10); past it the client gets error -32003 and the "
                  "work is cancelled")
      ->check(CLI::PositiveNumber);
  sub->add_option("--drain-timeout", o->drain_timeout_s,
                  "On SIGTERM/SIGINT, cut connections still busy after this long and cancel "
                  "their slow requests, seconds (default 10)")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--max-request-bytes", o->limits.max_request_bytes,
                  "Largest request line, bytes (default 1048576); larger closes the connection");
  sub->add_option("--max-batch", o->limits.max_batch_points,
                  "Most points or poses in one request (default 100000)");
  sub->add_option("--max-connections", o->limits.max_connections,
                  "Most open connections (default 256)");
  sub->add_option("--idle-timeout", o->limits.idle_timeout_s,
                  "Close connections idle this long, seconds (default 60)");
  sub->add_option("--clearance-max", o->clearance_max_m,
                  "Cap of clearance answers, metres (default 20)");
  sub->add_option("--max-plan-time", o->limits.max_plan_time_s,
                  "Cap of a plan request's search time, seconds (default 10)");
  sub->add_flag("--exact", o->exact,
                "Answer sunlit with exact ray tests even where the atlas knows the answer");
  sub->add_flag("--no-warm", o->no_warm,
                "Do not build the clearance map at start (the first clearance request builds it)");
  return [o]() { return run_serve(*o); };
}};

}  // namespace
