// The worker pool of slow requests (plan, shadow_volume, the batch form of solar_power), shared
// by the socket server (server.cpp) and the HTTP bridge (http_bridge.cpp) so that both have
// the same queue bound, cancellation and shutdown (docs/protocol.md, "Slow requests").
#pragma once

#include "helio/server/protocol.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

namespace helio::server::detail {

/// One slow request on its way through the worker pool. Shared by its caller (until it has
/// answered) and the worker (until it has run it); `cancelled` is how the caller tells the
/// worker that nobody waits for the result any more.
struct SlowJob {
  std::shared_ptr<const SlowCall> call;
  std::chrono::steady_clock::time_point deadline = std::chrono::steady_clock::time_point::max();
  std::uint64_t seq = 0;  // socket server: tells a late result from the connection's current job
  std::atomic<bool> cancelled{false};
  /// Called once on the worker thread with the reply (the socket server posts it to the
  /// connection's strand; the bridge fulfils a promise).
  std::function<void(Dispatcher::Outcome)> done;
  /// Called instead of done() for a job still queued at shutdown, when set.
  std::function<void()> dropped;

  RequestBudget budget() const {
    RequestBudget b;
    b.deadline = deadline;
    b.cancelled = &cancelled;
    return b;
  }
};

/// Threads that run slow requests, off the I/O threads, with a bounded queue: at most
/// `max_queued` jobs wait beyond the workers not running one.
class WorkerPool {
 public:
  WorkerPool(const Dispatcher& dispatcher, std::size_t max_queued)
      : dispatcher_(dispatcher), max_queued_(max_queued) {}
  ~WorkerPool() { shutdown(); }
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  void start(unsigned n) {
    {
      std::lock_guard lock(mutex_);
      workers_ += n;
    }
    for (unsigned i = 0; i < n; ++i) threads_.emplace_back([this] { work(); });
  }
  /// False (and the job untouched) when stopping, or when max_queued jobs wait already
  /// beyond the workers not running a job. (Counted from the workers started, not from those
  /// waiting: a worker just started may not be waiting yet.)
  bool submit(std::shared_ptr<SlowJob> job) {
    {
      std::lock_guard lock(mutex_);
      if (stopping_) return false;
      // Jobs abandoned while waiting (deadline passed, caller gone) free their place.
      std::erase_if(queue_, [](const std::shared_ptr<SlowJob>& j) { return j->cancelled.load(); });
      if (queue_.size() + running_.size() >= max_queued_ + workers_) return false;
      queue_.push_back(std::move(job));
    }
    cv_.notify_one();
    return true;
  }
  std::size_t queued() const {
    std::lock_guard lock(mutex_);
    return queue_.size();
  }
  /// Cancels what is queued (calling their dropped()) or running and joins the threads (a
  /// running job ends when it next polls its budget). With a time point, waits at most until
  /// then and returns false (threads not joined) if a job is still running. Idempotent.
  bool shutdown(std::optional<std::chrono::steady_clock::time_point> until = std::nullopt) {
    std::deque<std::shared_ptr<SlowJob>> dropped;
    {
      std::unique_lock lock(mutex_);
      stopping_ = true;
      for (auto& j : queue_) j->cancelled = true;
      dropped.swap(queue_);
      for (auto& j : running_) j->cancelled = true;
      cv_.notify_all();
    }
    for (auto& j : dropped)
      if (j->dropped) try {
          j->dropped();
        } catch (...) {
        }
    {
      std::unique_lock lock(mutex_);
      if (until && !cv_.wait_until(lock, *until, [&] { return running_.empty(); })) return false;
    }
    for (auto& t : threads_)
      if (t.joinable()) t.join();
    return true;
  }

 private:
  void work() {
    std::unique_lock lock(mutex_);
    for (;;) {
      cv_.wait(lock, [&] { return stopping_ || !queue_.empty(); });
      if (stopping_) return;
      std::shared_ptr<SlowJob> job = std::move(queue_.front());
      queue_.pop_front();
      running_.push_back(job);
      lock.unlock();
      // run() never throws; done() only posts or sets a value (bad_alloc at worst: the
      // deadline answers).
      Dispatcher::Outcome out = dispatcher_.run(*job->call, job->budget());
      // The place is free before the reply goes out, so that a caller sending its next
      // request on the reply finds it free.
      lock.lock();
      std::erase(running_, job);
      if (stopping_) cv_.notify_all();  // shutdown() waits for running_ to empty
      lock.unlock();
      try {
        job->done(std::move(out));
      } catch (...) {
      }
      lock.lock();
    }
  }

  const Dispatcher& dispatcher_;
  const std::size_t max_queued_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<std::shared_ptr<SlowJob>> queue_;
  std::vector<std::shared_ptr<SlowJob>> running_;
  std::vector<std::thread> threads_;
  std::size_t workers_ = 0;  // threads started
  bool stopping_ = false;
};

}  // namespace helio::server::detail
