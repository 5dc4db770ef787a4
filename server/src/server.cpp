// Asio server: one strand per connection, reads lines, answers them in order (protocol.cpp).
// Slow requests (plan, shadow_volume) run on a bounded worker pool; their connection waits
// for the result or for the request's deadline, whichever comes first.
#include "helio/server/server.hpp"

#include "helio/server/framing.hpp"

#include "worker_pool.hpp"

#include "helio/mapping/errors.hpp"

#include <asio.hpp>

#include <sys/stat.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <csignal>
#include <deque>
#include <functional>
#include <iostream>
#include <mutex>
#include <optional>
#include <system_error>
#include <thread>
#include <type_traits>
#include <unordered_map>
#include <vector>

namespace helio::server {

namespace {

/// What the server needs to reach every open connection (to drain them on stop).
class ConnectionBase {
 public:
  virtual ~ConnectionBase() = default;
  /// Finish the requests already read, then close. Thread-safe.
  virtual void drain() = 0;
  /// Close now. Thread-safe.
  virtual void abort() = 0;
};

using detail::SlowJob;
using detail::WorkerPool;

}  // namespace

/// Everything the connections share; Server::Impl is this (kept outside Server so that the
/// connection classes of this file may name it).
struct ServerCore {
  const shadow::Environment& env;
  ServerOptions options;
  Dispatcher dispatcher;
  asio::io_context io;
  asio::executor_work_guard<asio::io_context::executor_type> work;
  std::vector<std::unique_ptr<asio::ip::tcp::acceptor>> tcp_acceptors;
  std::vector<std::unique_ptr<asio::local::stream_protocol::acceptor>> unix_acceptors;
  std::vector<std::filesystem::path> unix_paths;
  std::unique_ptr<asio::signal_set> signals;
  asio::steady_timer drain_timer;
  std::vector<std::thread> threads;
  std::atomic<bool> stopping{false};
  std::atomic<bool> started{false};

  mutable std::mutex mutex;  // guards conns
  std::unordered_map<ConnectionBase*, std::weak_ptr<ConnectionBase>> conns;

  ServerCore(const shadow::Environment& e, ServerOptions o, std::optional<BundleInfo> b,
             CityServices s)
      : env(e),
        options(std::move(o)),
        dispatcher(e, std::move(b), options.limits, options.token, std::move(s)),
        work(asio::make_work_guard(io)),
        drain_timer(io) {}

  bool add(ConnectionBase* c, std::weak_ptr<ConnectionBase> w) {
    std::lock_guard lock(mutex);
    if (stopping || conns.size() >= options.limits.max_connections) return false;
    conns.emplace(c, std::move(w));
    return true;
  }
  void remove(ConnectionBase* c) {
    std::lock_guard lock(mutex);
    conns.erase(c);
  }
  std::vector<std::shared_ptr<ConnectionBase>> snapshot() {
    std::lock_guard lock(mutex);
    std::vector<std::shared_ptr<ConnectionBase>> out;
    for (auto& [p, w] : conns)
      if (auto s = w.lock()) out.push_back(std::move(s));
    return out;
  }

  template <class Acceptor>
  void accept(Acceptor& acceptor);
  void begin_stop();
  /// Polls until every connection has closed; cuts the rest at drain_deadline. The one
  /// pending poll keeps io running, so run() returns soon after the last connection ends.
  void watch_drain() {
    {
      std::lock_guard lock(mutex);
      if (conns.empty()) return;
    }
    if (std::chrono::steady_clock::now() >= drain_deadline)
      for (auto& c : snapshot()) c->abort();
    drain_timer.expires_after(std::chrono::milliseconds(20));
    drain_timer.async_wait([this](std::error_code ec) {
      if (!ec) watch_drain();
    });
  }
  std::chrono::steady_clock::time_point drain_deadline;
  // Declared last: destroyed (its threads joined) before the dispatcher and io they use.
  WorkerPool pool{dispatcher, options.limits.max_queued_jobs};
};

struct Server::Impl : ServerCore {
  using ServerCore::ServerCore;
};

namespace {

template <class Socket>
class Connection final : public ConnectionBase,
                         public std::enable_shared_from_this<Connection<Socket>> {
 public:
  Connection(ServerCore& server, Socket socket)
      : server_(server),
        socket_(std::move(socket)),
        timer_(socket_.get_executor()),
        deadline_timer_(socket_.get_executor()) {}

  void start() {
    asio::dispatch(socket_.get_executor(), [self = this->shared_from_this()] {
      self->last_input_ = std::chrono::steady_clock::now();
      self->arm_idle_timer(self->last_input_ + self->idle_timeout());
      self->read();
    });
  }

  void drain() override {
    asio::post(socket_.get_executor(), [self = this->shared_from_this()] {
      // Idle in a read with nothing sent: close. Otherwise the requests already sent (also
      // those still in the socket buffer, and a slow one on a worker) are answered first;
      // read() closes after them.
      if (self->reading_ && self->nothing_pending()) self->close();
    });
  }
  /// Over the connection limit: one error line, then close (never registered).
  void refuse(std::string message) {
    out_ = std::move(message);
    closed_ = true;
    asio::async_write(socket_, asio::buffer(out_),
                      [self = this->shared_from_this()](std::error_code, std::size_t) {
                        std::error_code ignored;
                        self->socket_.shutdown(asio::socket_base::shutdown_both, ignored);
                        self->socket_.close(ignored);
                      });
  }
  void abort() override {
    asio::post(socket_.get_executor(), [self = this->shared_from_this()] { self->close(); });
  }

 private:
  // Everything below runs on the connection's strand. One of three things is under way at a
  // time: a read, a write, or a slow job (while it runs, no further request is read, so the
  // replies stay in request order and a pipelining client cannot queue unbounded work).

  void read() {
    if (closed_ || reading_) return;
    framer_.compact();
    if (server_.stopping && nothing_pending()) {
      close();
      return;
    }
    reading_ = true;
    socket_.async_read_some(asio::buffer(chunk_),
                            [self = this->shared_from_this()](std::error_code ec, std::size_t n) {
                              self->reading_ = false;
                              self->last_input_ = std::chrono::steady_clock::now();
                              if (ec || self->closed_) {
                                self->close();
                                return;
                              }
                              self->framer_.append(std::string_view(self->chunk_.data(), n));
                              self->process();
                            });
  }

  /// No partial request buffered and no bytes waiting in the socket.
  bool nothing_pending() {
    std::error_code ec;
    return framer_.buffered() == 0 && socket_.available(ec) == 0;
  }

  /// One idle timer per connection, armed at start and re-armed from its own handler: moving
  /// a timer on every request costs a cancelled wait (a handler run) each time, which shows in
  /// the latency of small requests. Closes a connection waiting for input for idle_timeout_s.
  void arm_idle_timer(std::chrono::steady_clock::time_point when) {
    timer_.expires_at(when);
    timer_.async_wait([weak = this->weak_from_this()](std::error_code ec) {
      if (ec) return;
      auto self = weak.lock();
      if (!self || self->closed_) return;
      const auto now = std::chrono::steady_clock::now();
      const auto deadline = self->last_input_ + self->idle_timeout();
      if (self->reading_ && deadline <= now) {
        self->close();
        return;
      }
      // Busy answering, or input came meanwhile: look again at the new deadline.
      self->arm_idle_timer(std::max(deadline, now + std::chrono::milliseconds(1)));
    });
  }
  std::chrono::steady_clock::duration idle_timeout() const {
    return std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double>(server_.options.limits.idle_timeout_s));
  }

  /// Answers the complete lines buffered until one is slow (handed to the pool), then writes.
  void process() {
    while (!job_ && !close_after_) {
      const LineFramer::Next next = framer_.next();
      if (next.kind == LineFramer::Kind::need_more) break;
      if (next.kind == LineFramer::Kind::too_large) {
        pending_ += server_.dispatcher.too_large_reply();
        pending_ += '\n';
        close_after_ = true;
        break;
      }
      Dispatcher::Prepared prepared = server_.dispatcher.prepare(next.line, session_);
      if (prepared.slow) {
        submit(std::move(prepared.slow));
        continue;
      }
      pending_ += prepared.outcome.reply;
      pending_ += '\n';
      close_after_ = prepared.outcome.close;
    }
    if (close_after_) framer_.clear();
    flush();
  }

  /// Queues a slow call on the pool and arms its deadline; a full queue answers busy at once.
  void submit(std::shared_ptr<const SlowCall> call) {
    auto job = std::make_shared<SlowJob>();
    job->call = std::move(call);
    job->deadline = RequestBudget::from_now(server_.options.limits.max_request_time_s).deadline;
    job->seq = ++job_seq_;
    // The worker holds no reference to the connection: a connection closed meanwhile is
    // gone, and the late reply finds nobody (weak_ptr) and is dropped.
    job->done = [weak = this->weak_from_this(), ex = socket_.get_executor(),
                 seq = job->seq](Dispatcher::Outcome out) {
      asio::post(ex, [weak, seq, out = std::move(out)]() mutable {
        if (auto self = weak.lock()) self->job_finished(seq, std::move(out));
      });
    };
    if (!server_.pool.submit(job)) {
      pending_ += server_.dispatcher.busy_reply(*job->call);
      pending_ += '\n';
      return;
    }
    job_ = std::move(job);
    // No read or write is pending now, and the worker and the timer hold weak references:
    // the connection keeps itself alive until the job is answered or the connection closed.
    keep_alive_ = this->shared_from_this();
    if (job_->deadline == std::chrono::steady_clock::time_point::max()) return;  // no limit
    deadline_timer_.expires_at(job_->deadline);
    deadline_timer_.async_wait(
        [weak = this->weak_from_this(), seq = job_->seq](std::error_code ec) {
          if (ec) return;
          if (auto self = weak.lock()) self->job_expired(seq);
        });
  }

  void job_finished(std::uint64_t seq, Dispatcher::Outcome out) {
    if (closed_ || !job_ || job_->seq != seq) return;  // answered by its deadline already
    deadline_timer_.cancel();
    job_.reset();
    pending_ += out.reply;
    pending_ += '\n';
    close_after_ = close_after_ || out.close;
    const auto self = std::move(keep_alive_);
    process();
  }

  /// The deadline passed before the result: tell the client, cancel the work, go on.
  void job_expired(std::uint64_t seq) {
    if (closed_ || !job_ || job_->seq != seq) return;
    job_->cancelled = true;
    pending_ += server_.dispatcher.time_limit_reply(*job_->call);
    pending_ += '\n';
    job_.reset();
    const auto self = std::move(keep_alive_);
    process();
  }

  /// Writes what is pending; when all is written: close, wait for the slow job, or read.
  void flush() {
    if (closed_ || writing_) return;
    if (pending_.empty()) {
      if (close_after_)
        close();
      else if (!job_)
        read();
      return;
    }
    out_.swap(pending_);
    pending_.clear();
    writing_ = true;
    asio::async_write(socket_, asio::buffer(out_),
                      [self = this->shared_from_this()](std::error_code ec, std::size_t) {
                        self->writing_ = false;
                        self->out_.clear();
                        if (ec) {
                          self->close();
                          return;
                        }
                        self->flush();
                      });
  }

  void close() {
    if (closed_) return;
    closed_ = true;
    timer_.cancel();
    deadline_timer_.cancel();
    if (job_) {
      job_->cancelled = true;  // nobody waits for it any more
      job_.reset();
    }
    const auto self = std::move(keep_alive_);  // may be the last reference: released on return
    std::error_code ignored;
    socket_.shutdown(asio::socket_base::shutdown_both, ignored);
    socket_.close(ignored);
    server_.remove(this);
  }

  ServerCore& server_;
  Socket socket_;
  asio::steady_timer timer_;
  asio::steady_timer deadline_timer_;  // of job_
  std::array<char, 65536> chunk_{};
  LineFramer framer_{server_.options.limits.max_request_bytes};
  std::string out_;      // being written
  std::string pending_;  // replies to write next
  Dispatcher::Session session_;
  std::shared_ptr<SlowJob> job_;            // the slow request being answered, if any
  std::shared_ptr<Connection> keep_alive_;  // this, while job_ is set
  std::uint64_t job_seq_ = 0;
  bool reading_ = false;
  bool writing_ = false;
  std::chrono::steady_clock::time_point last_input_{};
  bool closed_ = false;
  bool close_after_ = false;  // close once pending_ is written
};

bool is_loopback(const asio::ip::address& a) {
  if (a.is_loopback()) return true;
  // ::ffff:127.x.y.z
  return a.is_v6() && a.to_v6().is_v4_mapped() &&
         asio::ip::make_address_v4(asio::ip::v4_mapped, a.to_v6()).is_loopback();
}

}  // namespace

template <class Acceptor>
void ServerCore::accept(Acceptor& acceptor) {
  using Strand = asio::strand<asio::io_context::executor_type>;
  using Socket = typename Acceptor::protocol_type::socket::template rebind_executor<Strand>::other;
  acceptor.async_accept(
      asio::make_strand(io), [this, &acceptor](std::error_code ec, Socket socket) {
        if (ec == asio::error::operation_aborted || stopping || !acceptor.is_open()) return;
        if (ec) {
          // Transient accept errors (EMFILE) must not end the loop; retry after a pause.
          auto t = std::make_shared<asio::steady_timer>(io, std::chrono::milliseconds(50));
          t->async_wait([this, &acceptor, t](std::error_code) {
            if (!stopping && acceptor.is_open()) accept(acceptor);
          });
          return;
        }
        if constexpr (std::is_same_v<typename Acceptor::protocol_type, asio::ip::tcp>) {
          // Replies are small and latency-bound: without TCP_NODELAY, Nagle's algorithm holds a
          // reply back until the client's (delayed) ACK arrives, up to 40 ms.
          std::error_code ignored;
          socket.set_option(asio::ip::tcp::no_delay(true), ignored);
        }
        auto conn = std::make_shared<Connection<Socket>>(*this, std::move(socket));
        if (add(conn.get(), conn)) {
          conn->start();
        } else {
          conn->refuse(Dispatcher::too_many_connections_reply() + "\n");
        }
        accept(acceptor);
      });
}

void ServerCore::begin_stop() {
  if (stopping.exchange(true)) return;
  asio::post(io, [this] {
    std::error_code ignored;
    for (auto& a : tcp_acceptors) a->close(ignored);
    for (auto& a : unix_acceptors) a->close(ignored);
    if (signals) signals->cancel(ignored);
    for (auto& c : snapshot()) c->drain();
    drain_deadline = std::chrono::steady_clock::now() +
                     std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                         std::chrono::duration<double>(options.drain_timeout_s));
    watch_drain();
    work.reset();
  });
}

namespace {
ServerOptions checked(ServerOptions o) {
  if (!(o.limits.max_request_time_s > 0))  // NaN too
    throw RangeError("--request-time-limit: must be > 0 s (got " +
                     std::to_string(o.limits.max_request_time_s) + ")");
  return o;
}
}  // namespace

Server::Server(const shadow::Environment& env, ServerOptions options,
               std::optional<BundleInfo> bundle, CityServices services)
    : impl_(std::make_unique<Impl>(env, checked(std::move(options)), std::move(bundle),
                                   std::move(services))) {}

Server::~Server() {
  stop();
  wait();
  impl_->pool.shutdown();  // joins a worker that wait() gave up on
  std::error_code ignored;
  for (const auto& p : impl_->unix_paths) std::filesystem::remove(p, ignored);
}

std::uint16_t Server::listen_tcp(const std::string& host, std::uint16_t port) {
  std::error_code ec;
  const std::string h = host == "localhost" ? "127.0.0.1" : host;
  const asio::ip::address addr = asio::ip::make_address(h, ec);
  if (ec) throw RangeError("--listen: '" + host + "' is not an IP address");
  if (!is_loopback(addr) && impl_->options.token.empty())
    throw RangeError("--listen: " + host +
                     " is not a loopback address; refusing to listen there without a token "
                     "(--token-file)");
  auto acceptor = std::make_unique<asio::ip::tcp::acceptor>(impl_->io);
  const asio::ip::tcp::endpoint ep(addr, port);
  acceptor->open(ep.protocol(), ec);
  if (!ec) acceptor->set_option(asio::socket_base::reuse_address(true), ec);
  if (!ec) acceptor->bind(ep, ec);
  if (!ec) acceptor->listen(asio::socket_base::max_listen_connections, ec);
  if (ec) throw InputError("--listen " + host + ":" + std::to_string(port) + ": " + ec.message());
  const std::uint16_t bound = acceptor->local_endpoint().port();
  impl_->tcp_acceptors.push_back(std::move(acceptor));
  return bound;
}

void Server::listen_unix(const std::filesystem::path& path) {
  std::error_code ec;
  const auto st = std::filesystem::symlink_status(path, ec);
  if (!ec && std::filesystem::exists(st)) {
    if (!std::filesystem::is_socket(st))
      throw InputError(path.string() + ": exists and is not a socket; refusing to replace it");
    asio::local::stream_protocol::socket probe(impl_->io);
    probe.connect(asio::local::stream_protocol::endpoint(path.string()), ec);
    if (!ec) throw InputError(path.string() + ": another server is listening there");
    std::filesystem::remove(path);
  }
  auto acceptor = std::make_unique<asio::local::stream_protocol::acceptor>(impl_->io);
  const asio::local::stream_protocol::endpoint ep(path.string());
  acceptor->open(ep.protocol(), ec);
  // The socket file gets its mode at bind from the umask; 0177 leaves 0600. Called before
  // start(), so no other thread of ours creates files meanwhile.
  if (!ec) {
    const mode_t old = ::umask(0177);
    acceptor->bind(ep, ec);
    ::umask(old);
  }
  if (!ec) {
    std::filesystem::permissions(
        path, std::filesystem::perms::owner_read | std::filesystem::perms::owner_write, ec);
  }
  if (!ec) acceptor->listen(asio::socket_base::max_listen_connections, ec);
  if (ec) throw InputError("--socket " + path.string() + ": " + ec.message());
  impl_->unix_paths.push_back(path);
  impl_->unix_acceptors.push_back(std::move(acceptor));
}

void Server::stop_on_signals() {
  impl_->signals = std::make_unique<asio::signal_set>(impl_->io, SIGINT, SIGTERM);
  impl_->signals->async_wait([this](std::error_code ec, int) {
    if (!ec) stop();
  });
}

void Server::start() {
  if (impl_->started.exchange(true)) return;
  for (auto& a : impl_->tcp_acceptors) impl_->accept(*a);
  for (auto& a : impl_->unix_acceptors) impl_->accept(*a);
  unsigned workers = impl_->options.workers;
  if (workers == 0) workers = std::max(1u, std::thread::hardware_concurrency());
  impl_->pool.start(workers);
  unsigned n = impl_->options.threads;
  if (n == 0) n = std::max(1u, std::thread::hardware_concurrency());
  for (unsigned i = 0; i < n; ++i) {
    impl_->threads.emplace_back([this] {
      // A handler that throws must not end the server: log and keep running.
      for (;;) {
        try {
          impl_->io.run();
          return;
        } catch (const std::exception& e) {
          std::cerr << "helio serve: error in a handler: " << e.what() << "\n";
        } catch (...) {
          std::cerr << "helio serve: unknown error in a handler\n";
        }
      }
    });
  }
}

void Server::stop() { impl_->begin_stop(); }

bool Server::wait() {
  if (!impl_->started) {
    // Never started: run the queued stop work here.
    impl_->io.run();
    return impl_->pool.shutdown();
  }
  for (auto& t : impl_->threads)
    if (t.joinable()) t.join();
  // Every connection has closed (and cancelled its job): the workers end with their jobs,
  // unless one is inside a step that does not poll; give them until a second past the
  // drain deadline.
  return impl_->pool.shutdown(std::max(impl_->drain_deadline, std::chrono::steady_clock::now()) +
                              std::chrono::seconds(1));
}

std::size_t Server::queued_jobs() const { return impl_->pool.queued(); }

std::size_t Server::connections() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->conns.size();
}

}  // namespace helio::server
