// RemoteEnvironment: blocking Asio client of the protocol (docs/protocol.md).
#include "helio/server/client.hpp"

#include "helio/server/protocol.hpp"
#include "helio/shadow/time.hpp"

#include <asio.hpp>

#include <sys/socket.h>
#include <sys/time.h>

#include <charconv>
#include <cmath>
#include <limits>
#include <string_view>

namespace helio::server {

using nlohmann::json;

struct RemoteEnvironment::Impl {
  asio::io_context io;
  asio::ip::tcp::socket tcp{io};
  asio::local::stream_protocol::socket local{io};
  bool is_unix = false;
  std::string buffer;  // bytes read past the last reply line
  long long next_id = 1;

  int fd() { return is_unix ? local.native_handle() : tcp.native_handle(); }

  void set_timeout(double seconds) {
    // Blocking reads fail with EAGAIN after this; that bounds every wait for a reply.
    timeval tv{};
    tv.tv_sec = static_cast<time_t>(seconds);
    tv.tv_usec = static_cast<suseconds_t>((seconds - double(tv.tv_sec)) * 1e6);
    ::setsockopt(fd(), SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    ::setsockopt(fd(), SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
  }

  void write_all(const std::string& s) {
    std::error_code ec;
    if (is_unix)
      asio::write(local, asio::buffer(s), ec);
    else
      asio::write(tcp, asio::buffer(s), ec);
    if (ec) throw RemoteError(0, "helio server: send failed: " + ec.message());
  }

  std::string read_line() {
    std::error_code ec;
    std::size_t n = is_unix ? asio::read_until(local, asio::dynamic_buffer(buffer), '\n', ec)
                            : asio::read_until(tcp, asio::dynamic_buffer(buffer), '\n', ec);
    if (ec && n == 0) throw RemoteError(0, "helio server: receive failed: " + ec.message());
    std::string line = buffer.substr(0, n - 1);
    buffer.erase(0, n);
    return line;
  }
};

json time_to_json(shadow::UtcTime t) {
  if (std::isfinite(t.unix_s)) {
    try {
      const std::string s = shadow::format_iso8601(t);
      if (shadow::parse_iso8601(s) == t) return s;
    } catch (const helio::Error&) {
    }
  }
  return t.unix_s;
}

namespace {

json vec3(const Eigen::Vector3d& p) { return json::array({p.x(), p.y(), p.z()}); }

double as_double(const json& j) {
  // The server sends null for a non-finite value.
  return j.is_null() ? std::numeric_limits<double>::quiet_NaN() : j.get<double>();
}

Eigen::Vector3d as_vec3(const json& j) {
  return {as_double(j.at(0)), as_double(j.at(1)), as_double(j.at(2))};
}

json pose_json(const shadow::Pose& pose) {
  return {{"position", vec3(pose.position)},
          {"heading_rad", pose.heading_rad},
          {"bank_rad", pose.bank_rad},
          {"pitch_rad", pose.pitch_rad}};
}

}  // namespace

RemoteEnvironment::RemoteEnvironment(const std::string& address, const std::string& token,
                                     double timeout_s)
    : impl_(std::make_unique<Impl>()) {
  std::error_code ec;
  if (address.rfind("unix:", 0) == 0 || address.find('/') != std::string::npos) {
    const std::string path = address.rfind("unix:", 0) == 0 ? address.substr(5) : address;
    impl_->is_unix = true;
    impl_->local.connect(asio::local::stream_protocol::endpoint(path), ec);
  } else {
    const auto colon = address.rfind(':');
    if (colon == std::string::npos || colon + 1 == address.size())
      throw RangeError("--connect: '" + address + "' is not HOST:PORT or unix:PATH");
    std::string host = address.substr(0, colon);
    if (host.size() >= 2 && host.front() == '[' && host.back() == ']')
      host = host.substr(1, host.size() - 2);
    if (host == "localhost") host = "127.0.0.1";
    unsigned long port = 0;
    try {
      std::size_t used = 0;
      port = std::stoul(address.substr(colon + 1), &used);
      if (used != address.size() - colon - 1 || port > 65535) throw std::invalid_argument("port");
    } catch (const std::exception&) {
      throw RangeError("--connect: '" + address + "': bad port");
    }
    const asio::ip::address ip = asio::ip::make_address(host, ec);
    if (ec) throw RangeError("--connect: '" + host + "' is not an IP address");
    impl_->tcp.connect(asio::ip::tcp::endpoint(ip, static_cast<std::uint16_t>(port)), ec);
    if (!ec) impl_->tcp.set_option(asio::ip::tcp::no_delay(true), ec);
  }
  if (ec)
    throw RemoteError(0, "cannot connect to helio server at " + address + ": " + ec.message());
  impl_->set_timeout(timeout_s);
  json hello_params = {{"protocol", kProtocolVersion}};
  if (!token.empty()) hello_params["token"] = token;
  hello_ = call("hello", hello_params);
  if (hello_.contains("limits") && hello_["limits"].contains("max_batch_points"))
    max_batch_ = std::max<std::size_t>(1, hello_["limits"]["max_batch_points"].get<std::size_t>());
  if (hello_.contains("limits") && hello_["limits"].contains("max_request_bytes"))
    max_request_bytes_ = hello_["limits"]["max_request_bytes"].get<std::size_t>();
  const json info = call("info");
  bounds_ = Eigen::AlignedBox3d(as_vec3(info.at("bounds").at("min")),
                                as_vec3(info.at("bounds").at("max")));
}

RemoteEnvironment::~RemoteEnvironment() = default;

json RemoteEnvironment::call(const std::string& method, const json& params) const {
  std::lock_guard lock(mutex_);
  const long long id = impl_->next_id++;
  impl_->write_all(
      json{{"jsonrpc", "2.0"}, {"id", id}, {"method", method}, {"params", params}}.dump() + "\n");
  return result_of(impl_->read_line(), method, id);
}

json RemoteEnvironment::result_of(const std::string& line, const std::string& method,
                                  long long id) const {
  json reply = json::parse(line, nullptr, false);
  if (reply.is_discarded() || !reply.is_object())
    throw RemoteError(0, "helio server: reply is not a JSON object");
  if (reply.contains("error")) {
    const json& e = reply["error"];
    throw RemoteError(e.value("code", 0), method + ": " + e.value("message", std::string("error")));
  }
  if (!reply.contains("id") || reply["id"] != id)
    throw RemoteError(0, "helio server: reply id does not match the request");
  if (!reply.contains("result")) throw RemoteError(0, "helio server: reply without result");
  return std::move(reply["result"]);
}

namespace {

shadow::Occupancy occupancy_of(const json& j) {
  const std::string s = j.is_string() ? j.get<std::string>() : std::string();
  if (s == "free") return shadow::Occupancy::free;
  if (s == "occupied") return shadow::Occupancy::occupied;
  if (s == "unknown") return shadow::Occupancy::unknown;
  throw RemoteError(0, "helio server: occupancy reply " + j.dump() +
                           " is none of \"free\", \"occupied\", \"unknown\"");
}

}  // namespace

shadow::Occupancy RemoteEnvironment::occupancy(const Eigen::Vector3d& p) const {
  return occupancy_of(call("occupancy", {{"point", vec3(p)}}).at("occupancy"));
}

double RemoteEnvironment::clearance(const Eigen::Vector3d& p) const {
  return as_double(call("clearance", {{"point", vec3(p)}}).at("clearance_m"));
}

bool RemoteEnvironment::sunlit(const Eigen::Vector3d& p, shadow::UtcTime t) const {
  return call("sunlit", {{"point", vec3(p)}, {"time", time_to_json(t)}}).at("sunlit").get<bool>();
}

double RemoteEnvironment::solar_power(const shadow::Pose& pose, shadow::UtcTime t) const {
  return as_double(
      call("solar_power", {{"pose", pose_json(pose)}, {"time", time_to_json(t)}}).at("power_w"));
}

namespace {

shadow::SunPosition sun_of(const json& r) {
  shadow::SunPosition s;
  s.azimuth_rad = as_double(r.at("azimuth_rad"));
  s.zenith_rad = as_double(r.at("zenith_rad"));
  s.apparent_zenith_rad = as_double(r.at("apparent_zenith_rad"));
  s.direction_enu = as_vec3(r.at("direction_enu"));
  return s;
}

/// Bytes of pipelined requests written before their replies are read: well under one server
/// read (64 KiB), so the requests fit the kernel's socket buffers and neither side blocks
/// writing while the other is not reading (the server reads no more until its replies are
/// written, docs/protocol.md "Back-pressure").
constexpr std::size_t kPipelineBytes = 16 * 1024;

}  // namespace

shadow::SunPosition RemoteEnvironment::sun(shadow::UtcTime t) const {
  return sun_of(call("sun", {{"time", time_to_json(t)}}));
}

std::vector<shadow::SunPosition> RemoteEnvironment::sun_batch(
    const std::vector<shadow::UtcTime>& times) const {
  // `sun` takes one time: the requests are pipelined, a chunk written at once and its replies
  // read in order. All replies of a chunk are read before an error is thrown, so none is left
  // in the stream for the next call.
  std::vector<shadow::SunPosition> out;
  out.reserve(times.size());
  std::string request;
  std::vector<std::string> lines;
  std::size_t begin = 0;
  while (begin < times.size()) {
    std::lock_guard lock(mutex_);
    const long long first_id = impl_->next_id;
    request.clear();
    std::size_t end = begin;
    while (end < times.size() && (end == begin || request.size() < kPipelineBytes)) {
      request += json{{"jsonrpc", "2.0"},
                      {"id", impl_->next_id++},
                      {"method", "sun"},
                      {"params", {{"time", time_to_json(times[end])}}}}
                     .dump();
      request += '\n';
      ++end;
    }
    impl_->write_all(request);
    lines.clear();
    for (std::size_t i = begin; i < end; ++i) lines.push_back(impl_->read_line());
    for (std::size_t i = 0; i < lines.size(); ++i)
      out.push_back(sun_of(result_of(lines[i], "sun", first_id + static_cast<long long>(i))));
    begin = end;
  }
  return out;
}

namespace {

/// Shortest text that reads back to the same double (std::to_chars, as nlohmann's dump
/// does); JSON has no non-finite numbers: null, as nlohmann writes them (the server refuses it).
void append_number(std::string& out, double v) {
  if (!std::isfinite(v)) {
    out += "null";
    return;
  }
  if (v == 0 && std::signbit(v)) {
    out += "-0.0";  // "-0" would reach nlohmann's reader (the general path) as the integer 0
    return;
  }
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

/// Reads the plain reply `{"id":ID,"jsonrpc":"2.0","result":{"KEY":[v,...]}}` (the shape
/// both server paths write) with exactly n values, appending them to `out`; false, with
/// `out` as it was, for anything else. Values: true / false (boolean) or a number / null
/// (NaN), read with std::from_chars, which rounds correctly as nlohmann's strtod does.
bool parse_plain_batch(std::string_view line, long long id, std::string_view key, bool boolean,
                       std::size_t n, std::vector<double>& out) {
  const std::size_t before = out.size();
  auto fail = [&] {
    out.resize(before);
    return false;
  };
  auto eat = [&](std::string_view token) {
    if (line.substr(0, token.size()) != token) return false;
    line.remove_prefix(token.size());
    return true;
  };
  char idbuf[24];
  const auto idr = std::to_chars(idbuf, idbuf + sizeof idbuf, id);
  if (!eat("{\"id\":") ||
      !eat(std::string_view(idbuf, static_cast<std::size_t>(idr.ptr - idbuf))) ||
      !eat(",\"jsonrpc\":\"2.0\",\"result\":{\"") || !eat(key) || !eat("\":["))
    return false;
  out.reserve(before + n);
  if (!eat("]")) {
    for (;;) {
      if (boolean) {
        if (eat("true"))
          out.push_back(1.0);
        else if (eat("false"))
          out.push_back(0.0);
        else
          return fail();
      } else if (eat("null")) {
        out.push_back(std::numeric_limits<double>::quiet_NaN());
      } else {
        double v = 0;
        const auto r = std::from_chars(line.data(), line.data() + line.size(), v);
        if (r.ec != std::errc() || r.ptr == line.data()) return fail();
        line.remove_prefix(static_cast<std::size_t>(r.ptr - line.data()));
        out.push_back(v);
      }
      if (eat("]")) break;
      if (!eat(",")) return fail();
    }
  }
  if (line != "}}" || out.size() - before != n) return fail();
  return true;
}

}  // namespace

void RemoteEnvironment::send_chunks(const std::string& method, const char* key, std::size_t count,
                                    const std::string& extra, const ItemWriter& write_item,
                                    const ChunkReader& read) const {
  // Chunks respect both server limits: items per request and bytes per request line.
  const std::size_t byte_budget =
      max_request_bytes_ > 8192 ? max_request_bytes_ - 4096 : max_request_bytes_ / 2;
  std::string request;
  std::size_t begin = 0;
  while (begin < count) {
    std::lock_guard lock(mutex_);
    const long long id = impl_->next_id++;
    request.clear();
    request += "{\"jsonrpc\":\"2.0\",\"id\":";
    request += std::to_string(id);
    request += ",\"method\":\"";
    request += method;
    request += "\",\"params\":{";
    request += extra;
    request += '"';
    request += key;
    request += "\":[";
    std::size_t end = begin;
    while (end < count && end - begin < max_batch_) {
      const std::size_t mark = request.size();
      if (end > begin) request += ',';
      write_item(request, end);
      if (end > begin && request.size() + 4 > byte_budget) {
        request.resize(mark);  // this item starts the next request
        break;
      }
      ++end;
    }
    request += "]}}\n";
    impl_->write_all(request);
    read(impl_->read_line(), id, end - begin);
    begin = end;
  }
}

namespace {

/// Appends "[x,y,z]" with the shortest round-tripping numbers.
void append_point(std::string& out, const Eigen::Vector3d& p) {
  out += '[';
  append_number(out, p.x());
  out += ',';
  append_number(out, p.y());
  out += ',';
  append_number(out, p.z());
  out += ']';
}

}  // namespace

std::vector<double> RemoteEnvironment::batch_values(const std::string& method, const char* key,
                                                    bool boolean,
                                                    const std::vector<Eigen::Vector3d>& points,
                                                    const std::string& extra) const {
  std::vector<double> out;
  out.reserve(points.size());
  send_chunks(
      method, "points", points.size(), extra,
      [&](std::string& text, std::size_t i) { append_point(text, points[i]); },
      [&](const std::string& line, long long id, std::size_t n) {
        if (parse_plain_batch(line, id, key, boolean, n, out)) return;
        // An error, or a shape the direct reader does not know: the general reader decides.
        json r = result_of(line, method, id);
        const json& values = r.at(key);
        if (!values.is_array() || values.size() != n)
          throw RemoteError(0, "helio server: " + method + " batch reply has the wrong size");
        for (const auto& v : values)
          out.push_back(boolean ? (v.get<bool>() ? 1.0 : 0.0) : as_double(v));
      });
  return out;
}

std::vector<bool> RemoteEnvironment::sunlit_batch(const std::vector<Eigen::Vector3d>& points,
                                                  shadow::UtcTime t) const {
  const std::vector<double> v =
      batch_values("sunlit", "sunlit", true, points, "\"time\":" + time_to_json(t).dump() + ",");
  return std::vector<bool>(v.begin(), v.end());
}

std::vector<shadow::Occupancy> RemoteEnvironment::occupancy_batch(
    const std::vector<Eigen::Vector3d>& points) const {
  std::vector<shadow::Occupancy> out;
  out.reserve(points.size());
  send_chunks(
      "occupancy", "points", points.size(), "",
      [&](std::string& text, std::size_t i) { append_point(text, points[i]); },
      [&](const std::string& line, long long id, std::size_t n) {
        const json r = result_of(line, "occupancy", id);
        const json& values = r.at("occupancy");
        if (!values.is_array() || values.size() != n)
          throw RemoteError(0, "helio server: occupancy batch reply has the wrong size");
        for (const auto& v : values) out.push_back(occupancy_of(v));
      });
  return out;
}

std::vector<double> RemoteEnvironment::clearance_batch(
    const std::vector<Eigen::Vector3d>& points) const {
  return batch_values("clearance", "clearance_m", false, points, "");
}

std::vector<double> RemoteEnvironment::solar_power_batch(const std::vector<shadow::Pose>& poses,
                                                         shadow::UtcTime t) const {
  std::vector<double> out;
  out.reserve(poses.size());
  send_chunks(
      "solar_power", "poses", poses.size(), "\"time\":" + time_to_json(t).dump() + ",",
      [&](std::string& text, std::size_t i) { text += pose_json(poses[i]).dump(); },
      [&](const std::string& line, long long id, std::size_t n) {
        const json r = result_of(line, "solar_power", id);
        const json& values = r.at("power_w");
        if (!values.is_array() || values.size() != n)
          throw RemoteError(0, "helio server: solar_power batch reply has the wrong size");
        for (const auto& v : values) out.push_back(as_double(v));
      });
  return out;
}

}  // namespace helio::server
