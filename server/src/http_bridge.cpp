// The HTTP bridge (http_bridge.hpp): cpp-httplib's server, the socket server's Dispatcher.
//
// Debian's cpp-httplib is a compiled library (libcpp-httplib.so) built with OpenSSL, zlib and
// Brotli support; its header changes the classes' layout with those options, so this file is
// compiled with the defines of its pkg-config file (server/CMakeLists.txt).
#include "helio/server/http_bridge.hpp"

#include "worker_pool.hpp"

#include "helio/mapping/errors.hpp"

#include <httplib.h>
#include <asio/ip/address.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <fstream>
#include <future>
#include <iostream>
#include <mutex>
#include <sstream>
#include <thread>

namespace helio::server {

namespace fs = std::filesystem;

#ifndef HELIO_DEFAULT_VIEWER_DIR
#define HELIO_DEFAULT_VIEWER_DIR ""
#endif

fs::path default_viewer_dir() { return fs::path(HELIO_DEFAULT_VIEWER_DIR); }

std::string content_type_of(const fs::path& file) {
  static const std::pair<const char*, const char*> kTypes[] = {
      {".html", "text/html; charset=utf-8"},
      {".js", "text/javascript; charset=utf-8"},  // RFC 9239: text/javascript for modules too
      {".mjs", "text/javascript; charset=utf-8"},
      {".css", "text/css; charset=utf-8"},
      {".json", "application/json"},
      {".map", "application/json"},
      {".glb", "model/gltf-binary"},
      {".gltf", "model/gltf+json"},
      {".png", "image/png"},
      {".jpg", "image/jpeg"},
      {".svg", "image/svg+xml"},
      {".ico", "image/vnd.microsoft.icon"},
      {".wasm", "application/wasm"},
      {".txt", "text/plain; charset=utf-8"},
  };
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  for (const auto& [e, type] : kTypes)
    if (ext == e) return type;
  return "application/octet-stream";
}

namespace {

using json = nlohmann::json;

std::string rpc_error(int code, const std::string& message) {
  return json{
      {"jsonrpc", "2.0"}, {"id", nullptr}, {"error", {{"code", code}, {"message", message}}}}
      .dump();
}

/// The body of a non-RPC error: {"error": {"status": 404, "message": "..."}}.
void api_error(httplib::Response& res, int status, const std::string& message) {
  res.status = status;
  res.set_content(json{{"error", {{"status", status}, {"message", message}}}}.dump(),
                  "application/json");
}

bool is_loopback(const asio::ip::address& a) {
  if (a.is_loopback()) return true;
  return a.is_v6() && a.to_v6().is_v4_mapped() &&
         asio::ip::make_address_v4(asio::ip::v4_mapped, a.to_v6()).is_loopback();
}

std::optional<std::string> read_file(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) return std::nullopt;
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return std::nullopt;
  return std::move(ss).str();
}

/// The reply of a slow call run on the shared worker pool (worker_pool.hpp): its result,
/// kBusy when the queue is full or the bridge stops, or kTimeLimit once the request's time
/// is up (the work is then cancelled cooperatively).
std::string answer_slow(detail::WorkerPool& pool, const Dispatcher& dispatcher,
                        std::shared_ptr<const SlowCall> call) {
  auto job = std::make_shared<detail::SlowJob>();
  job->call = std::move(call);
  job->deadline = RequestBudget::from_now(dispatcher.limits().max_request_time_s).deadline;
  auto reply = std::make_shared<std::promise<std::string>>();
  std::future<std::string> result = reply->get_future();
  job->done = [reply](Dispatcher::Outcome out) { reply->set_value(std::move(out.reply)); };
  job->dropped = [reply, &dispatcher, c = job->call] {
    reply->set_value(dispatcher.busy_reply(*c));
  };
  if (!pool.submit(job)) return dispatcher.busy_reply(*job->call);
  if (job->deadline == std::chrono::steady_clock::time_point::max()) return result.get();
  if (result.wait_until(job->deadline) == std::future_status::ready) return result.get();
  job->cancelled = true;  // nobody waits any more: the worker drops it or stops it
  return dispatcher.time_limit_reply(*job->call);
}

/// A request path to a file under `root`, or nullopt when it leaves it ("..", a backslash, a
/// NUL, or a symbolic link out of the directory). "" and ".../" mean index.html.
std::optional<fs::path> resolve_static(const fs::path& root, const std::string& url_path) {
  std::string rel = url_path;
  while (!rel.empty() && rel.front() == '/') rel.erase(0, 1);
  if (rel.empty() || rel.back() == '/') rel += "index.html";
  if (rel.find('\\') != std::string::npos || rel.find('\0') != std::string::npos)
    return std::nullopt;
  std::istringstream parts(rel);
  for (std::string seg; std::getline(parts, seg, '/');)
    if (seg == "..") return std::nullopt;
  std::error_code ec;
  const fs::path base = fs::canonical(root, ec);
  if (ec) return std::nullopt;
  const fs::path full = fs::weakly_canonical(base / rel, ec);
  if (ec) return std::nullopt;
  const auto [b, f] = std::mismatch(base.begin(), base.end(), full.begin(), full.end());
  if (b != base.end()) return std::nullopt;
  return full;
}

}  // namespace

struct HttpBridge::Impl {
  Impl(const shadow::Environment& e, ServerOptions o, std::optional<BundleInfo> b, CityServices s,
       HttpContent c)
      : options(std::move(o)),
        dispatcher(e, std::move(b), options.limits, options.token, std::move(s)),
        content(std::move(c)),
        pool(dispatcher, options.limits.max_queued_jobs) {}

  ServerOptions options;
  Dispatcher dispatcher;
  HttpContent content;
  httplib::Server http;
  std::thread thread;
  std::atomic<bool> started{false};
  std::atomic<bool> ended{false};  // the serving loop has returned
  detail::WorkerPool pool;

  /// The token rule: true, or false with the 401 reply set.
  bool authorized(const httplib::Request& req, httplib::Response& res) const {
    if (options.token.empty()) return true;
    const std::string auth = req.get_header_value("Authorization");
    const std::string prefix = "Bearer ";
    if (auth.size() > prefix.size() && auth.compare(0, prefix.size(), prefix) == 0 &&
        constant_time_equal(std::string_view(auth).substr(prefix.size()), options.token))
      return true;
    res.status = 401;
    res.set_header("WWW-Authenticate", "Bearer");
    res.set_content(
        rpc_error(error_code::kUnauthorized, auth.empty() ? "unauthorized: send the header "
                                                            "'Authorization: Bearer TOKEN'"
                                                          : "unauthorized: wrong token"),
        "application/json");
    return false;
  }

  void rpc(const httplib::Request& req, httplib::Response& res, std::string_view body) {
    if (!authorized(req, res)) return;
    // As a socket line: without its line end.
    while (!body.empty() && (body.back() == '\n' || body.back() == '\r')) body.remove_suffix(1);
    Dispatcher::Session session;
    session.authenticated = !options.token.empty();  // the header replaced hello
    Dispatcher::Prepared p = dispatcher.prepare(body, session);
    std::string reply =
        p.slow ? answer_slow(pool, dispatcher, std::move(p.slow)) : std::move(p.outcome.reply);
    res.set_content(std::move(reply), "application/json");
  }

  void static_file(const httplib::Request& req, httplib::Response& res) const {
    const fs::path& dir = content.viewer_dir;
    std::error_code ec;
    if (dir.empty() || !fs::is_directory(dir, ec)) {
      res.status = 404;
      res.set_content("helio serve: no viewer: the directory '" + dir.string() +
                          "' does not exist (build the helio_viewer target, or give "
                          "--viewer DIR); /rpc and /api/ still answer\n",
                      "text/plain; charset=utf-8");
      return;
    }
    const auto file = resolve_static(dir, req.path);
    if (!file) {
      res.status = 403;
      res.set_content("refused: '" + req.path + "' is outside the viewer directory\n",
                      "text/plain; charset=utf-8");
      return;
    }
    const auto bytes = fs::is_regular_file(*file, ec) ? read_file(*file) : std::nullopt;
    if (!bytes) {
      res.status = 404;
      res.set_content("not found: " + req.path + "\n", "text/plain; charset=utf-8");
      return;
    }
    res.set_header("Cache-Control", "no-cache");
    res.set_content(*bytes, content_type_of(*file));
  }

  /// Runs an /api/ provider: its bytes, or 404 when it is absent, or 500 with its error.
  template <class F>
  void provide(const httplib::Request& req, httplib::Response& res, bool present, F&& f,
               const char* type, const std::string& absent) const {
    if (!authorized(req, res)) return;
    if (!present) return api_error(res, 404, absent);
    try {
      std::optional<std::string> body = f();
      if (!body) return;  // f set the reply
      res.set_content(std::move(*body), type);
    } catch (const std::exception& e) {
      api_error(res, 500, std::string(req.path) + ": " + e.what());
    }
  }

  void routes();
};

void HttpBridge::Impl::routes() {
  // The body is read here whatever its Content-Type: httplib's own reading refuses a
  // form-encoded body over 8 KiB (413), and `curl -d` sends that type.
  http.Post("/rpc", [this](const httplib::Request& q, httplib::Response& r,
                           const httplib::ContentReader& read) {
    std::string body;
    const bool complete = read([&](const char* data, std::size_t n) {
      body.append(data, n);  // the length is bounded by set_payload_max_length
      return true;
    });
    // Not read whole (over the request limit, cut short): httplib has set the status, and
    // the error handler below writes the reply.
    if (complete) rpc(q, r, body);
  });
  http.Get("/api/scene.glb", [this](const httplib::Request& q, httplib::Response& r) {
    provide(
        q, r, bool(content.scene_glb), [&] { return std::optional(content.scene_glb()); },
        "model/gltf-binary", "no scene: this server serves a city; see /api/tiles");
  });
  http.Get("/api/tiles", [this](const httplib::Request& q, httplib::Response& r) {
    provide(
        q, r, bool(content.tiles_json), [&] { return std::optional(content.tiles_json()); },
        "application/json", "no tiles: this server serves one bundle; see /api/scene.glb");
  });
  http.Get(R"(/api/tiles/([^/]+)\.glb)", [this](const httplib::Request& q, httplib::Response& r) {
    const std::string id = q.matches[1];
    provide(
        q, r, bool(content.tile_glb),
        [&]() -> std::optional<std::string> {
          auto glb = content.tile_glb(id);
          if (!glb) api_error(r, 404, "unknown tile '" + id + "'");
          return glb;
        },
        "model/gltf-binary", "no tiles: this server serves one bundle; see /api/scene.glb");
  });
  http.Get("/api/replay", [this](const httplib::Request& q, httplib::Response& r) {
    provide(
        q, r, !content.replay_file.empty(),
        [&]() -> std::optional<std::string> {
          auto text = read_file(content.replay_file);
          if (!text) api_error(r, 404, content.replay_file.string() + ": cannot read the replay");
          return text;
        },
        "application/json", "no replay: start helio serve with --replay SIMDIR");
  });
  http.Get(R"(/api/.*)", [this](const httplib::Request& q, httplib::Response& r) {
    if (authorized(q, r)) api_error(r, 404, "no such endpoint: " + q.path);
  });
  http.Get(R"(/.*)",
           [this](const httplib::Request& q, httplib::Response& r) { static_file(q, r); });
  // Statuses httplib sets itself (a request too large, a bad request line, no route).
  http.set_error_handler(
      httplib::Server::HandlerWithResponse([this](const httplib::Request& q, httplib::Response& r) {
        if (!r.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
        if (r.status == 413 && q.path == "/rpc")
          r.set_content(dispatcher.too_large_reply(), "application/json");
        else
          api_error(r, r.status,
                    "HTTP " + std::to_string(r.status) + " for " + q.method + " " + q.path);
        return httplib::Server::HandlerResponse::Handled;
      }));
  http.set_exception_handler(
      [](const httplib::Request& q, httplib::Response& r, std::exception_ptr ep) {
        std::string what = "unknown error";
        try {
          if (ep) std::rethrow_exception(ep);
        } catch (const std::exception& e) {
          what = e.what();
        } catch (...) {
        }
        api_error(r, 500, q.path + ": " + what);
      });
}

HttpBridge::HttpBridge(const shadow::Environment& env, ServerOptions options,
                       std::optional<BundleInfo> bundle, CityServices services, HttpContent content)
    : impl_(std::make_unique<Impl>(env, std::move(options), std::move(bundle), std::move(services),
                                   std::move(content))) {
  Impl& m = *impl_;
  const unsigned threads = std::max(8u, m.options.threads);
  m.http.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
  m.http.set_payload_max_length(m.options.limits.max_request_bytes);
  // httplib gives each connection a thread: a client that sends half a request and waits
  // holds one for the read timeout, so it is shorter than the socket server's idle timeout.
  const auto idle = static_cast<time_t>(std::clamp(m.options.limits.idle_timeout_s, 1.0, 10.0));
  m.http.set_read_timeout(idle, 0);
  // An idle keep-alive connection holds its thread, and stop() waits for it, this long.
  m.http.set_keep_alive_timeout(std::min<time_t>(idle, 2));
  m.http.set_keep_alive_max_count(1000);
  m.routes();
}

HttpBridge::~HttpBridge() {
  stop();
  wait();
}

std::uint16_t HttpBridge::listen(const std::string& host, std::uint16_t port) {
  std::error_code ec;
  const std::string h = host == "localhost" ? "127.0.0.1" : host;
  const asio::ip::address addr = asio::ip::make_address(h, ec);
  if (ec) throw RangeError("--http: '" + host + "' is not an IP address");
  if (!is_loopback(addr) && impl_->options.token.empty())
    throw RangeError("--http: " + host +
                     " is not a loopback address; refusing to listen there without a token "
                     "(--token-file)");
  int bound = port;
  if (port == 0)
    bound = impl_->http.bind_to_any_port(h);
  else if (!impl_->http.bind_to_port(h, port))
    bound = -1;
  if (bound <= 0)
    throw InputError("--http " + host + ":" + std::to_string(port) +
                     ": cannot listen there (address in use or not available)");
  return static_cast<std::uint16_t>(bound);
}

void HttpBridge::start() {
  if (impl_->started.exchange(true)) return;
  unsigned workers = impl_->options.workers;
  if (workers == 0) workers = std::max(1u, std::thread::hardware_concurrency());
  impl_->pool.start(workers);
  impl_->thread = std::thread([this] {
    if (!impl_->http.listen_after_bind())
      std::cerr << "helio serve: the HTTP server stopped with an error\n";
    impl_->ended = true;
  });
  // httplib's stop() does nothing before its loop runs: wait for the loop, so that a stop()
  // right after start() is not lost.
  while (!impl_->http.is_running() && !impl_->ended)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

void HttpBridge::stop() {
  impl_->http.stop();
  impl_->pool.shutdown();  // callers waiting for a slow result get their deadline's answer
}

void HttpBridge::wait() {
  if (impl_->thread.joinable()) impl_->thread.join();
  impl_->pool.shutdown();
}

}  // namespace helio::server
