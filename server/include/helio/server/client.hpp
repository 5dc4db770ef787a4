// Client library: an Environment whose answers come from a Helio server over a socket, so
// planners and avoidance run against a server unchanged (docs/protocol.md).
#pragma once

#include "helio/mapping/errors.hpp"
#include "helio/shadow/environment.hpp"

#include <nlohmann/json.hpp>

#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace helio::server {

/// The server answered a request with an error (code from protocol.hpp's error_code), or the
/// connection failed (code 0).
class RemoteError : public helio::Error {
 public:
  RemoteError(int code, const std::string& message) : Error(message), code_(code) {}
  int code() const { return code_; }

 private:
  int code_;
};

/// One connection to a server. Thread-safe: calls from several threads are serialised on the
/// connection (use one RemoteEnvironment per thread for parallel queries).
class RemoteEnvironment final : public shadow::Environment {
 public:
  /// address: "HOST:PORT" (IPv4 or [IPv6]) for TCP, "unix:PATH" or a path containing '/' for
  /// a Unix socket. Sends `hello` (with the token if non-empty) and reads the bounds.
  /// timeout_s bounds each reply wait. Throws RemoteError when the server is unreachable or
  /// refuses, RangeError for a malformed address.
  explicit RemoteEnvironment(const std::string& address, const std::string& token = {},
                             double timeout_s = 30.0);
  ~RemoteEnvironment() override;
  RemoteEnvironment(const RemoteEnvironment&) = delete;
  RemoteEnvironment& operator=(const RemoteEnvironment&) = delete;

  Eigen::AlignedBox3d bounds() const override { return bounds_; }
  /// `occupancy` request (occupied() and occupied_batch() come from it).
  shadow::Occupancy occupancy(const Eigen::Vector3d& p) const override;
  double clearance(const Eigen::Vector3d& p) const override;
  bool sunlit(const Eigen::Vector3d& p, shadow::UtcTime t) const override;
  double solar_power(const shadow::Pose& pose, shadow::UtcTime t) const override;
  shadow::SunPosition sun(shadow::UtcTime t) const override;
  // Batch forms: one request per batch ("points" / "poses"), split only where the batch
  // exceeds the server's max_batch_points or max_request_bytes (from its hello).
  std::vector<shadow::Occupancy> occupancy_batch(
      const std::vector<Eigen::Vector3d>& points) const override;
  std::vector<double> clearance_batch(const std::vector<Eigen::Vector3d>& points) const override;
  std::vector<bool> sunlit_batch(const std::vector<Eigen::Vector3d>& points,
                                 shadow::UtcTime t) const override;
  std::vector<double> solar_power_batch(const std::vector<shadow::Pose>& poses,
                                        shadow::UtcTime t) const override;
  /// `sun` has no batch form in the protocol: one request per time, pipelined (a chunk of
  /// requests written at once, then their replies read), so a batch costs one round trip per
  /// 16 KiB of requests.
  std::vector<shadow::SunPosition> sun_batch(
      const std::vector<shadow::UtcTime>& times) const override;

  /// Sends one request and returns its "result"; throws RemoteError for an error reply.
  nlohmann::json call(const std::string& method,
                      const nlohmann::json& params = nlohmann::json::object()) const;
  /// The `hello` result.
  const nlohmann::json& server_hello() const { return hello_; }

 private:
  /// Batch requests written with std::to_chars, replies of the plain shape read directly
  /// (anything else through nlohmann::json); values as doubles (bools as 0 / 1).
  /// `extra` is the text of the other params members, each followed by a comma.
  std::vector<double> batch_values(const std::string& method, const char* key, bool boolean,
                                   const std::vector<Eigen::Vector3d>& points,
                                   const std::string& extra) const;
  /// Appends item i (a point or a pose) as JSON text to the request.
  using ItemWriter = std::function<void(std::string&, std::size_t)>;
  /// Reads one chunk's reply line: (line, request id, number of items in the chunk).
  using ChunkReader = std::function<void(const std::string&, long long, std::size_t)>;
  /// Sends `count` items as params `key`, in as few requests as the server's limits allow
  /// (max_batch_points items, max_request_bytes per line), each reply handed to `read` before
  /// the next request is sent.
  void send_chunks(const std::string& method, const char* key, std::size_t count,
                   const std::string& extra, const ItemWriter& write_item,
                   const ChunkReader& read) const;
  nlohmann::json result_of(const std::string& line, const std::string& method, long long id) const;
  struct Impl;
  std::unique_ptr<Impl> impl_;
  mutable std::mutex mutex_;
  nlohmann::json hello_;
  Eigen::AlignedBox3d bounds_;
  std::size_t max_batch_ = 100000;
  std::size_t max_request_bytes_ = std::size_t{1} << 20;
};

/// JSON for a time on the wire: the ISO 8601 string when it round-trips exactly through
/// format_iso8601 (whole milliseconds), else POSIX seconds as a number.
nlohmann::json time_to_json(shadow::UtcTime t);

}  // namespace helio::server
