// Internals of the method table (methods.hpp): what a handler gets and what the fast path
// hands its answer writers.
#pragma once

#include "params.hpp"

#include "helio/server/methods.hpp"
#include "helio/server/protocol.hpp"

#include <nlohmann/json.hpp>

#include <optional>
#include <string>
#include <vector>

namespace helio::server {
class Raycaster;

namespace detail {

/// Everything one call of a handler may use; the handler fills `result`.
struct CallContext {
  const shadow::Environment& env;
  const Limits& limits;
  const std::optional<BundleInfo>& bundle_info;
  const CityServices& services;
  const Raycaster* raycaster;  ///< Null without a city mesh.
  bool authenticated;
  const RequestBudget& budget;
  const Args& args;
  std::string time_limit_message;  ///< The kTimeLimit message of this method.
  nlohmann::json result;
};

/// A request the fast path has scanned and validated (point or points, and a time when the
/// method takes one).
struct FastArgs {
  const shadow::Environment& env;
  bool batch;
  const Eigen::Vector3d& point;
  const std::vector<Eigen::Vector3d>& points;
  shadow::UtcTime time;
};

/// Answer writers of the fast path (fast_path.cpp): append `"sunlit":...` (the result
/// object's member) to `out`; false when the environment misbehaved (the general path then
/// answers with its error).
bool fast_sunlit(const FastArgs& a, std::string& out);
bool fast_occupied(const FastArgs& a, std::string& out);

/// `plan`'s handler (plan_method.cpp).
void handle_plan(CallContext& c);

/// Whether a call of `method` with these params runs on the worker pool.
bool runs_on_worker(const MethodSpec& method, const Args& args, const CityServices& services);

/// JSON helpers shared by the handlers. A double for a reply; non-finite values become null.
nlohmann::json number(double v);
nlohmann::json vec3(const Eigen::Vector3d& v);

}  // namespace detail
}  // namespace helio::server
