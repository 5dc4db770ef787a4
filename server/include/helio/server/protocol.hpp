// The Helio wire protocol: newline-delimited JSON shaped like JSON-RPC 2.0 (docs/protocol.md).
//
// The Dispatcher turns one request line into one reply line. It owns no socket, so the
// server (server.hpp) and the tests drive it the same way; it never throws for client input.
#pragma once

#include "helio/mapping/bundle.hpp"
#include "helio/shadow/environment.hpp"
#include "helio/shadow/time.hpp"

#include <atomic>
#include <chrono>
#include <cstddef>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace helio::server {

/// Version answered by `hello`; bumped on incompatible changes.
inline constexpr int kProtocolVersion = 1;

/// Error codes of the replies: JSON-RPC 2.0's, plus two of the server range.
namespace error_code {
inline constexpr int kParseError = -32700;      ///< Not JSON (or nested too deeply).
inline constexpr int kInvalidRequest = -32600;  ///< JSON, but not a request object.
inline constexpr int kMethodNotFound = -32601;
inline constexpr int kInvalidParams = -32602;  ///< Missing / mistyped / non-finite / too many.
inline constexpr int kInternalError = -32603;  ///< The environment failed unexpectedly.
inline constexpr int kLimitExceeded = -32000;  ///< Request too large, too many connections.
inline constexpr int kUnauthorized = -32001;   ///< Token missing or wrong.
/// Valid request whose answer cannot be computed (no city mesh, a shadow volume that
/// failed or a sun below the horizon).
inline constexpr int kUnavailable = -32002;
/// A slow request (plan, shadow_volume) ran past Limits::max_request_time_s; it was
/// cancelled and its late result, if any, discarded. The connection stays open.
inline constexpr int kTimeLimit = -32003;
/// The server's queue of slow requests is full (Limits::max_queued_jobs); retry later.
/// The connection stays open.
inline constexpr int kBusy = -32004;
}  // namespace error_code

/// What the server tells clients about the data it serves (all optional, for `info`).
struct BundleInfo {
  std::string bundle_id;
  std::string crs;
  double origin_lat_deg = 0;  ///< Bundle origin, degrees north.
  double origin_lon_deg = 0;  ///< Bundle origin, degrees east.
  double origin_h_m = 0;      ///< Bundle origin, metres above the WGS84 ellipsoid.
  double resolution_m = 0;    ///< Occupancy voxel edge, metres.
  std::string atlas;          ///< Atlas file name, empty when none.
  /// The atlas's slots (for a viewer's time slider): how many, the first and the last, and
  /// the nominal spacing (0: not uniform). No slots: count 0.
  struct AtlasSlots {
    std::size_t count = 0;
    shadow::UtcTime first, last;
    double step_s = 0;
  } atlas_slots;
  std::string kind = "bundle";  ///< "bundle", or "city" (a city of tiles, docs/world.md).
  std::size_t tiles = 0;        ///< A city's tiles.
  double tile_size_m = 0;       ///< A city's tile size, metres.
};

/// Resource limits. Defaults are the documented ones (docs/protocol.md).
struct Limits {
  std::size_t max_request_bytes = std::size_t{1} << 20;  ///< One request line, bytes.
  std::size_t max_batch_points = 100000;                 ///< Points (or poses) per request.
  std::size_t max_connections = 256;                     ///< Open connections at once.
  double idle_timeout_s = 60.0;     ///< A connection with no input this long is closed, s.
  std::size_t max_json_depth = 64;  ///< Nesting of arrays/objects in a request.
  /// `plan`: the search's wall-clock limit is capped at this, s.
  double max_plan_time_s = 10.0;
  /// `plan`: most lattice nodes (bounds / resolution) a request may ask for.
  std::size_t max_plan_nodes = 10'000'000;
  /// Slow requests (plan, shadow_volume): from the moment the server has read the request
  /// to its reply, queueing included, s (> 0; infinity: no limit). Past it the client gets
  /// error_code::kTimeLimit.
  double max_request_time_s = 10.0;
  /// Slow requests waiting for a worker (not counting those running); one more is answered
  /// error_code::kBusy at once.
  std::size_t max_queued_jobs = 64;
};

/// The names of the protocol's methods (method_table() in methods.hpp), as `hello` lists them.
std::vector<std::string_view> method_names();

/// The time budget of one request and its cooperative cancellation.
struct RequestBudget {
  /// The reply must be ready by then; time_point::max(): no limit.
  std::chrono::steady_clock::time_point deadline = std::chrono::steady_clock::time_point::max();
  /// Set by the server to abandon the request (deadline passed, connection gone, shutdown).
  /// May be null.
  const std::atomic<bool>* cancelled = nullptr;
  /// True once cancelled or past the deadline.
  bool expired() const {
    return (cancelled && cancelled->load(std::memory_order_relaxed)) ||
           (deadline != std::chrono::steady_clock::time_point::max() &&
            std::chrono::steady_clock::now() >= deadline);
  }
  /// Seconds left before the deadline (infinity without one; may be negative).
  double remaining_s() const;
  /// A budget of `limit_s` seconds from now (infinity or a value too large: no deadline).
  static RequestBudget from_now(double limit_s, const std::atomic<bool>* cancelled = nullptr);
};

/// A parsed, authenticated, validated request of a slow method, waiting to be run (opaque;
/// protocol.cpp).
struct SlowCall;

class Raycaster;

/// Where a `plan` on a served city runs (docs/protocol.md, "plan on a city"): the
/// environment of one tile's frame, cut to the mission's box, and the maps between that frame
/// and the served coordinates (the city's CRS).
struct MissionFrame {
  std::shared_ptr<const shadow::Environment> env;
  std::function<Eigen::Vector3d(const Eigen::Vector3d&)> from_served;
  /// nullopt outside every tile.
  std::function<std::optional<Eigen::Vector3d>(const Eigen::Vector3d&)> to_served;
  std::string crs;   ///< The served coordinates' CRS.
  std::string tile;  ///< The id of the tile whose frame `env` is.
};

/// Makes the MissionFrame of a mission from `start` to `goal` (served coordinates), its box
/// grown by `margin_m` horizontally, for a flight from `departure` lasting at most `horizon_s`
/// (0: the departure only). Throws helio::InputError when the mission cannot be planned there
/// (a point in no tile, a flight outside the atlas's hours). Must be thread-safe.
using MissionFrameFactory =
    std::function<MissionFrame(const Eigen::Vector3d& start, const Eigen::Vector3d& goal,
                               double margin_m, shadow::UtcTime departure, double horizon_s)>;

/// What a Dispatcher serves beyond the Environment interface. Without a bundle, `raycast`
/// and `shadow_volume` answer kUnavailable and `plan` takes local coordinates only.
struct CityServices {
  /// Mesh (raycast, shadow_volume), building ids and origin (plan with geographic points).
  std::shared_ptr<const mapping::CityBundle> bundle;
  /// False while answering `clearance` would first build the clearance map (seconds on a
  /// city): such requests then run on a worker, not on an I/O thread. Empty: always ready.
  /// app sets it from LocalEnvironment::clearance_ready.
  std::function<bool()> clearance_ready = {};
  /// Converts (latitude deg, longitude deg, ellipsoidal height m) to the environment's
  /// coordinates, for requests with "frame": "wgs84" (docs/protocol.md). Empty: such
  /// requests are refused. Must be thread-safe.
  std::function<Eigen::Vector3d(const Eigen::Vector3d&)> from_wgs84 = {};
  /// A tiled city: where `plan` runs (app::city_mission_frames). Empty: `plan` runs on the
  /// served environment itself.
  MissionFrameFactory mission_frame = {};
};

/// Compares two strings in time that depends only on their lengths (for tokens).
bool constant_time_equal(std::string_view a, std::string_view b);

/// Answers requests against an Environment. Const and thread-safe when the Environment is.
class Dispatcher {
 public:
  /// `env` must outlive the dispatcher. A non-empty token makes `hello` with that token the
  /// required first request of every connection.
  Dispatcher(const shadow::Environment& env, std::optional<BundleInfo> bundle, Limits limits,
             std::string token = {}, CityServices services = {});

  /// State of one connection.
  struct Session {
    bool authenticated = false;
  };
  /// A reply line (without the newline) and whether the connection must be closed after it.
  struct Outcome {
    std::string reply;
    bool close = false;
  };

  /// Handles one request line (without its newline). Never throws. Common `sunlit` and
  /// `occupied` shapes take a fast path (fast_path.hpp) that gives the same reply text.
  Outcome handle(std::string_view line, Session& session) const;
  /// handle() without the fast path: every request through nlohmann::json (for tests and
  /// the fuzz target, which check that both paths agree).
  Outcome handle_general(std::string_view line, Session& session) const;

  /// A request line after parsing and validation: either answered already, or a call whose
  /// method runs on the worker pool (MethodSpec::cost, methods.hpp) for run(), which the
  /// server does on a worker thread.
  struct Prepared {
    Outcome outcome;                       ///< The reply when `slow` is null.
    std::shared_ptr<const SlowCall> slow;  ///< Non-null: still to be run.
  };
  /// Parses and answers a request, except that the work of a slow method is returned
  /// undone. Never throws (but bad_alloc, as any allocation).
  Prepared prepare(std::string_view line, Session& session) const;
  /// Does a slow call's work within `budget`: plan's search gets the remaining time as its
  /// wall-clock limit, shadow_volume polls budget.expired() between Boolean steps. A reply
  /// that is not ready before the deadline is time_limit_reply(). Never throws.
  Outcome run(const SlowCall& call, const RequestBudget& budget) const;
  /// The kTimeLimit reply of a slow call (names the method and the limit).
  std::string time_limit_reply(const SlowCall& call) const;
  /// The kBusy reply of a slow call refused because the queue is full.
  std::string busy_reply(const SlowCall& call) const;
  /// The method of a slow call ("plan", "shadow_volume").
  static const std::string& method_of(const SlowCall& call);
  /// The reply sent before closing a connection whose request line exceeds the limit.
  std::string too_large_reply() const;
  /// The reply sent to a connection refused because of max_connections.
  static std::string too_many_connections_reply();

  const Limits& limits() const { return limits_; }
  bool requires_token() const { return !token_.empty(); }

 private:
  Prepared prepare_general(std::string_view line, Session& session) const;
  /// The method's work and its reply (errors included) for an accepted request.
  Outcome compute(const SlowCall& call, bool authenticated, const RequestBudget& budget) const;
  std::string time_limit_message(const std::string& method) const;

  const shadow::Environment& env_;
  std::optional<BundleInfo> bundle_;
  Limits limits_;
  std::string token_;
  CityServices services_;
  std::shared_ptr<const Raycaster> raycaster_;  // null without a mesh
};

}  // namespace helio::server
