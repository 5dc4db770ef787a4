// A raw newline-JSON client for the server tests: real sockets, blocking, every read bounded
// by a receive timeout so a broken server fails the test instead of hanging it.
#pragma once

#include <asio.hpp>
#include <nlohmann/json.hpp>

#include <sys/socket.h>
#include <sys/time.h>

#include <optional>
#include <string>

namespace helio::server::test {

class LineClient {
 public:
  /// TCP to 127.0.0.1:port.
  explicit LineClient(unsigned short port, double timeout_s = 5.0) : tcp_(io_) {
    tcp_.connect({asio::ip::make_address("127.0.0.1"), port});
    tcp_.set_option(asio::ip::tcp::no_delay(true));
    set_timeout(tcp_.native_handle(), timeout_s);
  }
  /// Unix socket at path.
  explicit LineClient(const std::string& path, double timeout_s = 5.0) : tcp_(io_), unix_(true) {
    local_.connect(asio::local::stream_protocol::endpoint(path));
    set_timeout(local_.native_handle(), timeout_s);
  }

  void send(const std::string& bytes) {
    if (unix_)
      asio::write(local_, asio::buffer(bytes));
    else
      asio::write(tcp_, asio::buffer(bytes));
  }
  void send_json(const nlohmann::json& j) { send(j.dump() + "\n"); }

  /// The next line, or nullopt on end of stream / error / timeout.
  std::optional<std::string> read_line() {
    std::error_code ec;
    const std::size_t n = unix_ ? asio::read_until(local_, asio::dynamic_buffer(buf_), '\n', ec)
                                : asio::read_until(tcp_, asio::dynamic_buffer(buf_), '\n', ec);
    if (ec || n == 0) return std::nullopt;
    std::string line = buf_.substr(0, n - 1);
    buf_.erase(0, n);
    return line;
  }
  /// The next line parsed; a JSON null when there is none.
  nlohmann::json read_json() {
    auto line = read_line();
    if (!line) return nullptr;
    return nlohmann::json::parse(*line, nullptr, false);
  }
  nlohmann::json call(const nlohmann::json& request) {
    send_json(request);
    return read_json();
  }
  /// True when the server has closed the connection (reads end of stream).
  bool closed_by_peer() {
    std::error_code ec;
    char c;
    const std::size_t n =
        unix_ ? local_.read_some(asio::buffer(&c, 1), ec) : tcp_.read_some(asio::buffer(&c, 1), ec);
    return n == 0 && (ec == asio::error::eof || ec == asio::error::connection_reset);
  }
  void close() {
    std::error_code ec;
    if (unix_)
      local_.close(ec);
    else
      tcp_.close(ec);
  }

 private:
  static void set_timeout(int fd, double s) {
    timeval tv{};
    tv.tv_sec = static_cast<time_t>(s);
    tv.tv_usec = static_cast<suseconds_t>((s - double(tv.tv_sec)) * 1e6);
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  }
  asio::io_context io_;
  asio::ip::tcp::socket tcp_;
  asio::local::stream_protocol::socket local_{io_};
  bool unix_ = false;
  std::string buf_;
};

}  // namespace helio::server::test
