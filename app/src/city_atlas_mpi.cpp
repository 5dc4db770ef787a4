// A city's atlas on MPI ranks (app/city_atlas_run.hpp; the choice argued in docs/cluster.md).
//
// Dynamic load balancing by a dispatcher: rank 0's main thread answers requests. A worker
// rank sends a request carrying the record of the unit it just finished (nothing the first
// time) and receives the index of its next unit, or kNoMoreUnits. A second thread of rank 0
// computes units too, taking them from the same atomic cursor over the plan's order (largest
// estimated cost first). Only rank 0's main thread calls MPI (MPI_THREAD_FUNNELED).
// Every rank computes the plan from the city's files and checks that it has rank 0's.
#include "helio/app/city_atlas_run.hpp"

#include "helio/mapping/errors.hpp"

#include <mpi.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <mutex>
#include <thread>

namespace helio::app {
namespace fs = std::filesystem;

namespace {

constexpr int kTagRequest = 1;  ///< Worker -> rank 0: a finished unit's record (or none).
constexpr int kTagWork = 2;     ///< Rank 0 -> worker: the next unit's index or kNoMoreUnits.
constexpr long long kNoMoreUnits = -1;
/// How long rank 0's main thread sleeps when no request and no local result is waiting:
/// short against a unit (tens of ms to minutes), long enough to cost no CPU to speak of.
constexpr auto kPollInterval = std::chrono::milliseconds(1);

/// MPI_Init_thread / MPI_Finalize around a run.
class MpiSession {
 public:
  MpiSession() {
    int provided = 0;
    MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
    if (provided < MPI_THREAD_FUNNELED) {
      MPI_Finalize();
      throw Error("city atlas: the MPI library does not provide MPI_THREAD_FUNNELED");
    }
  }
  ~MpiSession() { MPI_Finalize(); }
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;
  int rank() const { return rank_; }
  int size() const { return size_; }

 private:
  int rank_ = 0;
  int size_ = 1;
};

/// True on every rank when `ok` is true on every rank.
bool all_ranks(bool ok) {
  int mine = ok ? 1 : 0, all = 0;
  MPI_Allreduce(&mine, &all, 1, MPI_INT, MPI_LAND, MPI_COMM_WORLD);
  return all == 1;
}

/// What rank 0 and the workers must agree on: the city and the units, in order.
std::string plan_fingerprint(const CityAtlasPlan& plan) {
  std::string f = plan.manifest.city_digest + "/" + std::to_string(plan.manifest.units.size());
  for (const std::size_t i : plan.order) f += "/" + plan.manifest.units[i].file;
  return f;
}

/// A unit's outcome as sent to rank 0: the record, or the error that stopped it.
struct Report {
  long long unit = kNoMoreUnits;  ///< kNoMoreUnits: no unit (a worker's first request).
  UnitResult result;
  std::string error;
};

std::string encode(const Report& r) {
  nlohmann::json j;
  j["unit"] = r.unit;
  if (r.unit == kNoMoreUnits) return j.dump();
  j["error"] = r.error;
  j["computed"] = r.result.computed;
  j["sha256"] = r.result.unit.sha256;
  j["bytes"] = r.result.unit.bytes;
  j["cpu_s"] = r.result.unit.cpu_s;
  return j.dump();
}

Report decode(const std::string& text, const CityAtlasPlan& plan) {
  const nlohmann::json j = nlohmann::json::parse(text);
  Report r;
  r.unit = j.at("unit").get<long long>();
  if (r.unit == kNoMoreUnits) return r;
  r.error = j.at("error").get<std::string>();
  r.result.unit = plan.manifest.units.at(static_cast<std::size_t>(r.unit));
  r.result.computed = j.at("computed").get<bool>();
  r.result.unit.sha256 = j.at("sha256").get<std::string>();
  r.result.unit.bytes = j.at("bytes").get<std::uint64_t>();
  r.result.unit.cpu_s = j.at("cpu_s").get<double>();
  return r;
}

Report run_reported(const CityAtlasPlan& plan, std::size_t i) {
  Report r;
  r.unit = static_cast<long long>(i);
  try {
    r.result = run_unit(plan, i);
  } catch (const std::exception& e) {
    r.error = e.what();
  }
  return r;
}

void worker_loop(const CityAtlasPlan& plan) {
  Report last;  // none yet
  for (;;) {
    const std::string msg = encode(last);
    MPI_Send(msg.data(), static_cast<int>(msg.size()), MPI_CHAR, 0, kTagRequest, MPI_COMM_WORLD);
    long long unit = kNoMoreUnits;
    MPI_Recv(&unit, 1, MPI_LONG_LONG, 0, kTagWork, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    if (unit == kNoMoreUnits) return;
    last = run_reported(plan, static_cast<std::size_t>(unit));
  }
}

/// Rank 0: hands out units, computes on a second thread, collects every unit's record.
class Dispatcher {
 public:
  Dispatcher(const CityAtlasPlan& plan, int ranks, const UnitProgress& progress)
      : plan_(plan),
        workers_(ranks - 1),
        progress_(progress),
        results_(plan.manifest.units.size()) {}

  std::vector<UnitResult> run() {
    std::thread local([this] { compute_locally(); });
    while (workers_ > 0 || !local_done_.load()) {
      const bool answered = answer_one_request();
      const bool collected = collect_local();
      if (!answered && !collected) std::this_thread::sleep_for(kPollInterval);
    }
    local.join();
    collect_local();
    if (!first_error_.empty()) throw Error(first_error_);
    return std::move(results_);
  }

 private:
  std::optional<std::size_t> next_unit() {
    const std::size_t k = cursor_.fetch_add(1);
    if (k >= plan_.order.size()) return std::nullopt;
    return plan_.order[k];
  }

  void compute_locally() {
    while (const auto i = next_unit()) {
      Report r = run_reported(plan_, *i);
      const std::lock_guard lock(mutex_);
      local_reports_.push_back(std::move(r));
    }
    local_done_ = true;
  }

  /// One worker's request, if one is waiting: record its unit, send it the next.
  bool answer_one_request() {
    int waiting = 0;
    MPI_Status status;
    MPI_Iprobe(MPI_ANY_SOURCE, kTagRequest, MPI_COMM_WORLD, &waiting, &status);
    if (!waiting) return false;
    int bytes = 0;
    MPI_Get_count(&status, MPI_CHAR, &bytes);
    std::string msg(static_cast<std::size_t>(bytes), '\0');
    MPI_Recv(msg.data(), bytes, MPI_CHAR, status.MPI_SOURCE, kTagRequest, MPI_COMM_WORLD,
             MPI_STATUS_IGNORE);
    record(decode(msg, plan_), status.MPI_SOURCE);
    const auto next = next_unit();
    const long long unit = next ? static_cast<long long>(*next) : kNoMoreUnits;
    MPI_Send(&unit, 1, MPI_LONG_LONG, status.MPI_SOURCE, kTagWork, MPI_COMM_WORLD);
    if (!next) --workers_;
    return true;
  }

  bool collect_local() {
    std::vector<Report> reports;
    {
      const std::lock_guard lock(mutex_);
      reports.swap(local_reports_);
    }
    for (auto& r : reports) record(std::move(r), 0);
    return !reports.empty();
  }

  void record(Report r, int rank) {
    if (r.unit == kNoMoreUnits) return;
    const auto i = static_cast<std::size_t>(r.unit);
    if (!r.error.empty() && first_error_.empty()) {
      first_error_ = "city atlas: unit " + plan_.manifest.units[i].file + " failed on rank " +
                     std::to_string(rank) + ": " + r.error;
    }
    results_[i] = std::move(r.result);
    if (progress_) progress_(++done_, results_.size());
  }

  const CityAtlasPlan& plan_;
  int workers_;
  const UnitProgress& progress_;
  std::vector<UnitResult> results_;
  std::atomic<std::size_t> cursor_{0};
  std::atomic<bool> local_done_{false};
  std::mutex mutex_;
  std::vector<Report> local_reports_;
  std::size_t done_ = 0;
  std::string first_error_;
};

}  // namespace

CityAtlasRunResult run_city_atlas_mpi(const CityAtlasRequest& request,
                                      const UnitProgress& progress) {
  MpiSession mpi;
  // Every rank plans from the same files; a failure there (bad city, an atlas of another
  // city) is the same on every rank, so each throws its own error without a hang.
  CityAtlasPlan plan = plan_city_atlas(request);
  // Before any rank writes: the broadcast below waits for it.
  if (mpi.rank() == 0) prepare_output(plan);
  std::string fingerprint = plan_fingerprint(plan);
  unsigned long long length = fingerprint.size();
  MPI_Bcast(&length, 1, MPI_UNSIGNED_LONG_LONG, 0, MPI_COMM_WORLD);
  std::string root(length, '\0');
  if (mpi.rank() == 0) root = fingerprint;
  MPI_Bcast(root.data(), static_cast<int>(length), MPI_CHAR, 0, MPI_COMM_WORLD);
  if (!all_ranks(root == fingerprint)) {
    throw InputError(
        "city atlas: the ranks read different cities or plans; run every rank on one shared "
        "copy of " +
        request.city_dir.string());
  }
  CityAtlasRunResult out;
  out.ranks = mpi.size();
  if (mpi.rank() != 0) {
    worker_loop(plan);
    out.is_root = false;
    return out;
  }
  std::vector<UnitResult> results;
  try {
    results = Dispatcher(plan, mpi.size(), progress).run();
  } catch (const Error&) {
    throw;  // every worker has been told to stop: MPI_Finalize does not hang
  } catch (const std::exception& e) {
    std::fprintf(stderr, "helio: internal error on rank 0: %s\n", e.what());
    MPI_Abort(MPI_COMM_WORLD, 3);
  }
  out = finish_city_atlas(plan, results);
  out.ranks = mpi.size();
  return out;
}

}  // namespace helio::app
