// The HTTP bridge of `helio serve --http` (docs/protocol.md, "HTTP bridge"): the web viewer's
// static files, POST /rpc (one protocol request per HTTP request, answered by the same
// Dispatcher and method table as the socket server) and GET /api/... (the scene as glTF, a
// city's tiles, a simulation replay). HTTP is cpp-httplib's (Debian's libcpp-httplib-dev);
// httplib stays inside http_bridge.cpp.
#pragma once

#include "helio/mapping/mesh_export.hpp"
#include "helio/server/protocol.hpp"
#include "helio/server/server.hpp"
#include "helio/shadow/environment.hpp"

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace helio::server {

/// What the bridge serves besides /rpc. Every provider may be empty (its endpoint then answers
/// 404 with a JSON error saying so); each is called from HTTP threads, possibly at once, and
/// may throw (the client gets 500 with the message, the server goes on).
struct HttpContent {
  /// The viewer's files (GET / and GET /<file>); a missing directory answers 404 naming it.
  std::filesystem::path viewer_dir;
  /// GET /api/scene.glb: the served bundle's buildings as one GLB.
  std::function<std::string()> scene_glb;
  /// GET /api/tiles: a city's tile list (JSON text).
  std::function<std::string()> tiles_json;
  /// GET /api/tiles/ID.glb: that tile's GLB, nullopt for an unknown id.
  std::function<std::optional<std::string>(const std::string& id)> tile_glb;
  /// GET /api/replay: a replay.json written by `helio simulate`; empty: none.
  std::filesystem::path replay_file;
};

/// The directory the build's `helio_viewer` target fills (${PROJECT_BINARY_DIR}/viewer/dist),
/// the default of `helio serve --viewer`.
std::filesystem::path default_viewer_dir();

/// The Content-Type the bridge sends for a file name (by extension; unknown ones are
/// application/octet-stream).
std::string content_type_of(const std::filesystem::path& file);

/// Life cycle as Server: construct, listen(), start(), stop(), wait(). The token rule of
/// ServerOptions::token: every /rpc and /api/ request must carry "Authorization: Bearer TOKEN"
/// (else 401 with a kUnauthorized reply); it replaces `hello` (requests start authenticated).
/// Slow methods run on `options.workers` threads of the bridge's own, with the socket server's
/// queue bound (kBusy) and time limit (kTimeLimit).
class HttpBridge {
 public:
  /// `env` must outlive the bridge and be safe to query from several threads.
  HttpBridge(const shadow::Environment& env, ServerOptions options,
             std::optional<BundleInfo> bundle, CityServices services, HttpContent content);
  ~HttpBridge();
  HttpBridge(const HttpBridge&) = delete;
  HttpBridge& operator=(const HttpBridge&) = delete;

  /// Binds host:port (port 0 picks a free one) and returns the bound port. A host that is not
  /// a loopback address is refused (RangeError) unless a token is configured; a port that
  /// cannot be bound is an InputError.
  std::uint16_t listen(const std::string& host, std::uint16_t port);
  /// Serves on a thread of its own and returns.
  void start();
  /// Stops accepting and ends the serving thread's loop. Idempotent, any thread.
  void stop();
  /// Blocks until the serving thread and the workers have ended (after stop()).
  void wait();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// One GLB in memory from meshes (mapping::export_meshes through a temporary file, so the
/// axes and node extras are exactly those of `helio export`: glTF y-up, (x, z, -y)).
std::string meshes_to_glb(const std::vector<mapping::ExportMesh>& meshes);

/// The buildings of a bundle as export meshes: one per building with triangles, named by its
/// id, with attributes building_id, height_m (the source's height attribute when it has one,
/// else the mesh's vertical extent; height_source says which) and parent_id for a part.
/// `move` maps the bundle's local coordinates to the served frame.
std::vector<mapping::ExportMesh> building_meshes(
    const mapping::CityBundle& bundle,
    const std::function<Eigen::Vector3d(const Eigen::Vector3d&)>& move = {});

}  // namespace helio::server
