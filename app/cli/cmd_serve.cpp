// `helio serve`: the environment server over a city bundle (docs/protocol.md).
#include "command_registry.hpp"

#include "helio/app/city_environment.hpp"
#include "helio/app/world.hpp"
#include "helio/mapping/city.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/mapping/geodesy.hpp"
#include "helio/server/http_bridge.hpp"
#include "helio/server/server.hpp"

#include <nlohmann/json.hpp>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <unordered_set>

namespace {

struct ServeOptions {
  std::string bundle;
  std::string atlas;
  std::vector<std::string> listen;
  std::string socket;
  std::string http;
  std::string viewer = helio::server::default_viewer_dir().string();
  std::string replay;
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

/// "HOST:PORT" or "[V6]:PORT"; for `option` "--http" also a bare PORT (on 127.0.0.1).
std::pair<std::string, std::uint16_t> split_host_port(const std::string& text,
                                                      const std::string& option = "--listen") {
  auto colon = text.rfind(':');
  if (colon == std::string::npos && option == "--http")
    return split_host_port("127.0.0.1:" + text, option);
  if (colon == std::string::npos)
    throw helio::RangeError(option + ": '" + text + "' is not HOST:PORT");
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
    throw helio::RangeError(option + ": '" + text + "': port must be 0..65535");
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

/// What `helio serve` serves: one bundle's world or a city of tiles, and what the servers
/// are told about it. Declared before the servers, destroyed after them.
struct Served {
  std::optional<helio::app::World> world;
  std::shared_ptr<const helio::app::CityEnvironment> city;
  const helio::shadow::Environment* env = nullptr;
  std::optional<helio::server::BundleInfo> info;
  helio::server::CityServices services;
};

void open_served(const ServeOptions& o, Served& s) {
  helio::app::WorldUse use;
  use.max_clearance_m = o.clearance_max_m;
  if (helio::mapping::is_city(o.bundle)) {
    // A city of tiles: tiles open on first use, at most --max-open-tiles at once.
    helio::app::CityEnvironmentOptions co;
    co.max_open_tiles = o.max_open_tiles;
    co.use = use;
    if (o.exact) co.shadow_mode = helio::shadow::ShadowMode::exact;
    std::cerr << "helio serve: city " << o.bundle << "\n";
    s.city = std::make_shared<const helio::app::CityEnvironment>(o.bundle, o.atlas, co);
    s.services.from_wgs84 = [c = s.city.get()](const Eigen::Vector3d& g) {
      return c->from_wgs84(g);
    };
    s.services.mission_frame = helio::app::city_mission_frames(s.city);
    // A tile's clearance map is built on its first clearance query: always on a worker.
    s.services.clearance_ready = [] { return false; };
    s.env = s.city.get();
    s.info = s.city->info();
    return;
  }
  helio::app::WorldSource source;
  source.bundle = o.bundle;
  source.atlas = o.atlas;
  if (o.exact) source.shadow_mode = helio::shadow::ShadowMode::exact;
  std::cerr << "helio serve: loading " << o.bundle << "\n";
  s.world.emplace(helio::app::open_world(source, use));
  s.env = s.world->env.get();
  s.info = s.world->info;
  s.services = s.world->services();
}

/// A city's tiles for the viewer (docs/protocol.md, "HTTP bridge"): vertices are CRS metres
/// (easting, northing, height) minus `offset`, so that every tile lands in one scene and
/// float32 keeps millimetres. Each tile's bundle frame goes to the CRS exactly, point by point
/// through PROJ: the tile's topocentric frame to WGS 84 (LocalFrame), then WGS 84 to the CRS
/// (the city's own conversion), heights carried through as the import does.
class CityTiles {
 public:
  explicit CityTiles(const helio::app::CityEnvironment& city) : city_(city) {
    Eigen::AlignedBox2d extent;
    double h = std::numeric_limits<double>::infinity();
    for (const auto& t : city.manifest().tiles) {
      extent.extend(t.bounds);
      h = std::min(h, t.origin.h_m);
    }
    const Eigen::Vector2d c = extent.center();
    offset_ = {std::round(c.x()), std::round(c.y()), std::round(h)};
  }

  std::string tiles_json() const {
    const auto& m = city_.manifest();
    nlohmann::json tiles = nlohmann::json::array();
    for (const auto& t : m.tiles) {
      // Heights from the tile's metadata (its buildings' box about the tile origin).
      const auto meta = helio::mapping::load_bundle_metadata(city_.city_dir() / t.file);
      double lo = t.origin.h_m, hi = t.origin.h_m;
      if (!meta.bbox.isEmpty()) lo += meta.bbox.min().z(), hi += meta.bbox.max().z();
      tiles.push_back({{"id", t.id},
                       {"min", {t.bounds.min().x(), t.bounds.min().y(), lo}},
                       {"max", {t.bounds.max().x(), t.bounds.max().y(), hi}},
                       {"buildings", t.buildings}});
    }
    return nlohmann::json{{"crs", m.crs},
                          {"reference_offset", {offset_.x(), offset_.y(), offset_.z()}},
                          {"tile_size_m", m.tile_size_m},
                          {"tiles", std::move(tiles)}}
        .dump();
  }

  std::optional<std::string> tile_glb(const std::string& id) const {
    const helio::mapping::CityTile* tile = nullptr;
    for (const auto& t : city_.manifest().tiles)
      if (t.id == id) tile = &t;
    if (!tile) return std::nullopt;
    {
      std::lock_guard lock(mutex_);
      if (auto it = cache_.find(id); it != cache_.end()) return it->second;
    }
    auto bundle = helio::mapping::load_bundle_geometry(city_.city_dir() / tile->file);
    // Meshes of other tiles' buildings reaching in are served by their own tile.
    const std::unordered_set<std::string> copies(bundle.metadata.neighbour_buildings.begin(),
                                                 bundle.metadata.neighbour_buildings.end());
    std::erase_if(bundle.buildings, [&](const auto& b) { return copies.contains(b.id); });
    const helio::mapping::LocalFrame frame(tile->origin);
    const auto meshes = helio::server::building_meshes(bundle, [&](const Eigen::Vector3d& v) {
      const helio::mapping::GeoPoint g = frame.to_geodetic(v);
      return Eigen::Vector3d(city_.from_wgs84({g.lat_deg, g.lon_deg, g.h_m}) - offset_);
    });
    std::string glb = helio::server::meshes_to_glb(meshes);
    std::lock_guard lock(mutex_);
    if (cache_.size() >= kCachedTiles) cache_.erase(cache_.begin());
    cache_.emplace(id, glb);
    return glb;
  }

 private:
  static constexpr std::size_t kCachedTiles = 16;
  const helio::app::CityEnvironment& city_;
  Eigen::Vector3d offset_;
  mutable std::mutex mutex_;
  mutable std::map<std::string, std::string> cache_;
};

/// The bridge's content: the viewer, the scene or the tiles, the replay.
helio::server::HttpContent http_content(const ServeOptions& o, const Served& s) {
  helio::server::HttpContent c;
  c.viewer_dir = o.viewer;
  if (s.city) {
    auto tiles = std::make_shared<CityTiles>(*s.city);
    c.tiles_json = [tiles] { return tiles->tiles_json(); };
    c.tile_glb = [tiles](const std::string& id) { return tiles->tile_glb(id); };
  } else {
    // Built on first request, then kept (the bundle does not change while served).
    struct Scene {
      std::once_flag once;
      std::string glb;
    };
    auto scene = std::make_shared<Scene>();
    c.scene_glb = [scene, bundle = s.world->bundle] {
      std::call_once(scene->once, [&] {
        scene->glb = helio::server::meshes_to_glb(helio::server::building_meshes(*bundle));
      });
      return scene->glb;
    };
  }
  if (!o.replay.empty()) {
    std::filesystem::path f = o.replay;
    if (std::filesystem::is_directory(f)) f /= "replay.json";
    if (!std::filesystem::is_regular_file(f))
      throw helio::InputError("--replay " + o.replay + ": no " + f.string() +
                              " (a directory written by helio simulate --out)");
    c.replay_file = f;
  }
  return c;
}

/// Builds the clearance map meanwhile (see below), waits for a signal to stop the servers,
/// then for them.
int wait_for_stop(const ServeOptions& o, Served& served, helio::server::Server& server,
                  helio::server::HttpBridge* http) {
  // The clearance map (a distance transform of the whole bundle, ~30 s for the Berlin tile
  // at 1 m) is built on first use; build it now, off the I/O threads, so that the first
  // clearance request does not wait that long. Queries meanwhile are answered; clearance
  // ones wait for it (std::call_once in LocalEnvironment).
  std::thread warm;
  std::atomic<bool> warm_done{false};
  auto& world = served.world;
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
  const bool workers_done = server.wait();  // returns once a signal has stopped it
  if (http) {
    http->stop();
    http->wait();
  }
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

int run_serve(const ServeOptions& o) {
  using namespace helio::server;
  ServerOptions so;
  so.limits = o.limits;
  so.threads = o.threads;
  so.workers = o.workers;
  so.drain_timeout_s = o.drain_timeout_s;
  if (!o.token_file.empty()) so.token = read_token(o.token_file);
  Served served;  // outlives the servers (declared first, destroyed last)
  open_served(o, served);
  // The socket server also runs with --http alone (listening nowhere): it owns the signals.
  auto server = std::make_unique<Server>(*served.env, so, served.info, served.services);
  std::unique_ptr<HttpBridge> http;
  if (!o.http.empty())
    http = std::make_unique<HttpBridge>(*served.env, so, served.info, served.services,
                                        http_content(o, served));
  std::vector<std::string> listen = o.listen;
  if (listen.empty() && o.socket.empty() && !http) listen.push_back("127.0.0.1:7531");
  for (const auto& l : listen) {
    const auto [host, port] = split_host_port(l);
    const std::uint16_t bound = server->listen_tcp(host, port);
    std::cout << "listening tcp " << host << ":" << bound << std::endl;
  }
  if (!o.socket.empty()) {
    server->listen_unix(o.socket);
    std::cout << "listening unix " << o.socket << std::endl;
  }
  if (http) {
    const auto [host, port] = split_host_port(o.http, "--http");
    const std::uint16_t bound = http->listen(host, port);
    std::cout << "listening http " << host << ":" << bound << std::endl;
    const std::string url_host = host.find(':') != std::string::npos ? "[" + host + "]" : host;
    std::cerr << "helio serve: viewer at http://" << url_host << ":" << bound << "/\n";
  }
  server->stop_on_signals();
  server->start();
  if (http) http->start();
  return wait_for_stop(o, served, *server, http.get());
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
  sub->add_option("--http", o->http,
                  "Serve the web viewer and the HTTP bridge (POST /rpc, GET /api/...) on "
                  "HOST:PORT or PORT (127.0.0.1; port 0 picks one). Non-loopback needs "
                  "--token-file, whose token every /rpc and /api/ request then carries as "
                  "'Authorization: Bearer TOKEN'");
  sub->add_option(
      "--viewer", o->viewer,
      "Directory of the viewer's files for --http (default: the build's, " + o->viewer + ")");
  sub->add_option("--replay", o->replay,
                  "A directory written by helio simulate (its replay.json), served at "
                  "GET /api/replay with --http");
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
