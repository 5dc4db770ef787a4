// helio_load: a load driver for `helio serve`, like redis-benchmark. C clients (one
// connection each, all on one event-loop thread by default) send requests with pipeline depth
// P (P requests written at once, the next P after all replies, as redis-benchmark -P does)
// until N requests are answered; or, with --rate R, open loop: each client sends at fixed
// times (R/C per second) and latency is measured from the intended send time, so a server
// that falls behind is charged for it (no coordinated omission).
//
//   helio_load --connect 127.0.0.1:7531 --clients 50 --pipeline 16 --requests 1000000
//   helio_load --method batch --batch 10000 --clients 2 --requests 500
//   helio_load --rate 10000 --clients 10 --pipeline 1 --requests 100000
//
// Prints requests/s, points/s, and latency percentiles p50 / p99 / p99.9 in milliseconds.
#define ASIO_STANDALONE
#include <asio.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <iostream>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <vector>

namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

struct Options {
  std::string connect = "127.0.0.1:7531";
  int clients = 50;
  int pipeline = 1;
  long requests = 100000;
  std::string method = "sunlit";  // sunlit | batch
  int batch = 10000;
  double rate = 0;  // requests/s over all clients; 0: closed loop
  std::string time = "2026-06-21T12:00:00+02:00";
  int threads = 1;
  int distinct = 1024;  // distinct request lines (random points) cycled through
};

[[noreturn]] void usage(const char* why) {
  std::fprintf(stderr,
               "helio_load: %s\n"
               "usage: helio_load [--connect HOST:PORT|unix:PATH] [--clients C] [--pipeline P]\n"
               "                  [--requests N] [--method sunlit|batch] [--batch POINTS]\n"
               "                  [--rate REQ_PER_S] [--time ISO8601] [--threads T]\n",
               why);
  std::exit(2);
}

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage(("missing value after " + a).c_str());
      return argv[++i];
    };
    if (a == "--connect")
      o.connect = value();
    else if (a == "--clients")
      o.clients = std::stoi(value());
    else if (a == "--pipeline")
      o.pipeline = std::stoi(value());
    else if (a == "--requests")
      o.requests = std::stol(value());
    else if (a == "--method")
      o.method = value();
    else if (a == "--batch")
      o.batch = std::stoi(value());
    else if (a == "--rate")
      o.rate = std::stod(value());
    else if (a == "--time")
      o.time = value();
    else if (a == "--threads")
      o.threads = std::stoi(value());
    else if (a == "-h" || a == "--help")
      usage("help");
    else
      usage(("unknown option " + a).c_str());
  }
  if (o.clients < 1 || o.pipeline < 1 || o.requests < 1 || o.batch < 1 || o.threads < 1 ||
      o.rate < 0)
    usage("counts must be positive");
  if (o.method != "sunlit" && o.method != "batch") usage("--method is sunlit or batch");
  return o;
}

/// Blocking one-shot request (for `info` before the run).
json blocking_call(asio::io_context& io, const std::string& address, const std::string& line) {
  std::string buf;
  auto finish = [&](auto& sock) {
    asio::write(sock, asio::buffer(line + "\n"));
    const std::size_t n = asio::read_until(sock, asio::dynamic_buffer(buf), '\n');
    return json::parse(buf.substr(0, n - 1));
  };
  if (address.rfind("unix:", 0) == 0) {
    asio::local::stream_protocol::socket s(io);
    s.connect(asio::local::stream_protocol::endpoint(address.substr(5)));
    return finish(s);
  }
  const auto colon = address.rfind(':');
  asio::ip::tcp::socket s(io);
  s.connect({asio::ip::make_address(address.substr(0, colon)),
             static_cast<unsigned short>(std::stoi(address.substr(colon + 1)))});
  return finish(s);
}

struct Shared {
  Options opt;
  std::vector<std::string> lines;  // each ends with '\n'
  std::atomic<long> issued{0};
  std::atomic<long> errors{0};
  Clock::time_point start;
};

/// One connection. Socket is asio::ip::tcp::socket or asio::local::stream_protocol::socket.
template <class Socket>
class Client : public std::enable_shared_from_this<Client<Socket>> {
 public:
  Client(Shared& sh, Socket s, int index)
      : sh_(sh), sock_(std::move(s)), timer_(sock_.get_executor()), index_(index) {}

  std::vector<std::uint32_t> latencies_ns;

  void start() {
    read();
    if (sh_.opt.rate > 0) {
      period_ = std::chrono::duration_cast<Clock::duration>(
          std::chrono::duration<double>(sh_.opt.clients / sh_.opt.rate));
      // Spread the clients' phases over one period.
      next_ = sh_.start + period_ * index_ / sh_.opt.clients;
      timer_.expires_at(next_);
      timer_.async_wait([self = this->shared_from_this()](std::error_code ec) {
        if (!ec) self->tick();
      });
    } else {
      send_burst();
    }
  }

 private:
  bool claim() { return sh_.issued.fetch_add(1) < sh_.opt.requests; }

  void send_burst() {
    out_.clear();
    const auto now = Clock::now();
    for (int i = 0; i < sh_.opt.pipeline; ++i) {
      if (!claim()) break;
      out_ += sh_.lines[static_cast<std::size_t>(line_++) % sh_.lines.size()];
      sent_.push_back(now);
    }
    if (out_.empty()) return done();
    write();
  }

  void tick() {
    if (!claim()) {
      if (sent_.empty()) done();  // else the last reply closes the connection
      return;
    }
    sent_.push_back(next_);
    pending_write_ += sh_.lines[static_cast<std::size_t>(line_++) % sh_.lines.size()];
    if (!writing_) write();
    next_ += period_;
    timer_.expires_at(next_);
    timer_.async_wait([self = this->shared_from_this()](std::error_code ec) {
      if (!ec) self->tick();
    });
  }

  void write() {
    if (sh_.opt.rate > 0) {
      out_.swap(pending_write_);
      pending_write_.clear();
    }
    writing_ = true;
    asio::async_write(sock_, asio::buffer(out_),
                      [self = this->shared_from_this()](std::error_code ec, std::size_t) {
                        self->writing_ = false;
                        if (ec) return self->fail(ec);
                        if (self->sh_.opt.rate > 0 && !self->pending_write_.empty()) self->write();
                      });
  }

  void read() {
    sock_.async_read_some(asio::buffer(chunk_),
                          [self = this->shared_from_this()](std::error_code ec, std::size_t n) {
                            if (ec) return self->fail(ec);
                            self->received(n);
                          });
  }

  void received(std::size_t n) {
    in_.append(chunk_.data(), n);
    std::size_t begin = 0;
    const auto now = Clock::now();
    for (;;) {
      const std::size_t end = in_.find('\n', begin);
      if (end == std::string::npos) break;
      // Replies are in order: the oldest request outstanding is the one answered.
      if (in_.compare(begin, 6, "{\"id\":") != 0 || in_.find("\"error\"", begin) < end)
        ++sh_.errors;
      begin = end + 1;
      if (sent_.empty()) {
        ++sh_.errors;
        continue;
      }
      const long long ns =
          std::chrono::duration_cast<std::chrono::nanoseconds>(now - sent_.front()).count();
      latencies_ns.push_back(
          static_cast<std::uint32_t>(std::clamp<long long>(ns, 0, 0xffffffffLL)));
      sent_.pop_front();
      if (sh_.opt.rate <= 0 && sent_.empty()) send_burst();
    }
    in_.erase(0, begin);
    if (sh_.opt.rate > 0 && sent_.empty() && sh_.issued.load() >= sh_.opt.requests) return done();
    if (!closed_) read();
  }

  void fail(std::error_code ec) {
    if (closed_) return;
    std::fprintf(stderr, "helio_load: client %d: %s\n", index_, ec.message().c_str());
    ++sh_.errors;
    done();
  }
  void done() {
    if (closed_) return;
    closed_ = true;
    std::error_code ignored;
    timer_.cancel();
    sock_.close(ignored);
  }

  Shared& sh_;
  Socket sock_;
  asio::steady_timer timer_;
  int index_;
  std::array<char, 65536> chunk_{};
  std::string in_, out_, pending_write_;
  std::deque<Clock::time_point> sent_;
  long line_ = 0;
  bool writing_ = false, closed_ = false;
  Clock::duration period_{};
  Clock::time_point next_;
};

double percentile(const std::vector<std::uint32_t>& sorted, double q) {
  if (sorted.empty()) return 0;
  const std::size_t i =
      std::min(sorted.size() - 1, static_cast<std::size_t>(q * double(sorted.size())));
  return sorted[i] / 1e6;  // ms
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  Shared sh;
  sh.opt = o;
  asio::io_context setup;
  json info;
  try {
    info = blocking_call(setup, o.connect, R"({"id":0,"method":"info"})");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "helio_load: cannot reach %s: %s\n", o.connect.c_str(), e.what());
    return 1;
  }
  if (!info.contains("result")) {
    std::fprintf(stderr, "helio_load: info failed: %s\n", info.dump().c_str());
    return 1;
  }
  const auto& b = info["result"]["bounds"];
  // Random points in the mapped volume (seeded: runs are repeatable).
  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<double> ux(b["min"][0].get<double>(), b["max"][0].get<double>()),
      uy(b["min"][1].get<double>(), b["max"][1].get<double>()),
      uz(std::max(0.0, b["min"][2].get<double>()), b["max"][2].get<double>());
  auto pt = [&] {
    char buf[96];
    std::snprintf(buf, sizeof buf, "[%.2f,%.2f,%.2f]", ux(rng), uy(rng), uz(rng));
    return std::string(buf);
  };
  const int distinct = o.method == "batch" ? 8 : o.distinct;
  for (int i = 0; i < distinct; ++i) {
    std::string line = "{\"id\":" + std::to_string(i + 1) + ",\"method\":\"sunlit\",\"params\":{";
    if (o.method == "sunlit") {
      line += "\"point\":" + pt();
    } else {
      line += "\"points\":[";
      for (int k = 0; k < o.batch; ++k) {
        if (k) line += ',';
        line += pt();
      }
      line += "]";
    }
    line += ",\"time\":\"" + o.time + "\"}}\n";
    sh.lines.push_back(std::move(line));
  }
  {  // One request first: a server error (bad time, batch over the limit) ends the run here.
    json r = blocking_call(setup, o.connect, sh.lines[0].substr(0, sh.lines[0].size() - 1));
    if (r.contains("error")) {
      std::fprintf(stderr, "helio_load: the server refuses the request: %s\n",
                   r["error"].dump().c_str());
      return 1;
    }
  }

  std::vector<std::unique_ptr<asio::io_context>> ios;
  for (int t = 0; t < o.threads; ++t) ios.push_back(std::make_unique<asio::io_context>());
  using Tcp = Client<asio::ip::tcp::socket>;
  using Unix = Client<asio::local::stream_protocol::socket>;
  std::vector<std::shared_ptr<Tcp>> tcp;
  std::vector<std::shared_ptr<Unix>> local;
  const bool is_unix = o.connect.rfind("unix:", 0) == 0;
  for (int c = 0; c < o.clients; ++c) {
    auto& io = *ios[static_cast<std::size_t>(c % o.threads)];
    if (is_unix) {
      asio::local::stream_protocol::socket s(io);
      s.connect(asio::local::stream_protocol::endpoint(o.connect.substr(5)));
      local.push_back(std::make_shared<Unix>(sh, std::move(s), c));
    } else {
      const auto colon = o.connect.rfind(':');
      asio::ip::tcp::socket s(io);
      s.connect({asio::ip::make_address(o.connect.substr(0, colon)),
                 static_cast<unsigned short>(std::stoi(o.connect.substr(colon + 1)))});
      s.set_option(asio::ip::tcp::no_delay(true));
      tcp.push_back(std::make_shared<Tcp>(sh, std::move(s), c));
    }
  }
  sh.start = Clock::now();
  for (auto& c : tcp) c->start();
  for (auto& c : local) c->start();
  std::vector<std::thread> threads;
  for (auto& io : ios) threads.emplace_back([&io] { io->run(); });
  for (auto& t : threads) t.join();
  const double seconds = std::chrono::duration<double>(Clock::now() - sh.start).count();

  std::vector<std::uint32_t> all;
  for (auto& c : tcp) all.insert(all.end(), c->latencies_ns.begin(), c->latencies_ns.end());
  for (auto& c : local) all.insert(all.end(), c->latencies_ns.begin(), c->latencies_ns.end());
  std::sort(all.begin(), all.end());
  const double rps = double(all.size()) / seconds;
  const long points_per_request = o.method == "batch" ? o.batch : 1;
  std::printf("====== helio %s%s ======\n",
              o.method == "batch" ? "sunlit batch of " : "sunlit single point",
              o.method == "batch" ? std::to_string(o.batch).c_str() : "");
  std::printf("  %zu requests completed in %.2f seconds\n", all.size(), seconds);
  std::printf(
      "  %d parallel clients, pipeline %d%s\n", o.clients, o.pipeline,
      o.rate > 0
          ? (", open loop at " + std::to_string(static_cast<long>(o.rate)) + " req/s").c_str()
          : "");
  std::printf("  errors: %ld\n", sh.errors.load());
  std::printf("  throughput: %.1f requests per second, %.0f points per second\n", rps,
              rps * double(points_per_request));
  std::printf("  latency (ms): p50 %.3f  p99 %.3f  p99.9 %.3f  max %.3f\n", percentile(all, 0.50),
              percentile(all, 0.99), percentile(all, 0.999), all.empty() ? 0.0 : all.back() / 1e6);
  return sh.errors.load() == 0 && static_cast<long>(all.size()) == o.requests ? 0 : 1;
}
