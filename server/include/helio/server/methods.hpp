// The table of protocol methods (docs/protocol.md): for each method its name, whether it runs
// on the worker pool, its parameters (each of one kind with one validator) and its handler.
// The general path (Dispatcher) and the fast path (fast_path.cpp) both read it, so they
// cannot disagree about which methods and parameters exist or what a valid value is;
// `helio query` and the conformance tests read the names and parameters from it too.
#pragma once

#include <cstddef>
#include <span>
#include <string>
#include <string_view>

namespace helio::server {

/// The kind of a parameter value; each kind has exactly one validator (params.cpp), shared by
/// every method and by both paths.
enum class ParamKind {
  point,      ///< [x, y, z], finite numbers, metres.
  points,     ///< Array of points, at most Limits::max_batch_points.
  direction,  ///< [dx, dy, dz], finite, not all zero.
  time,       ///< ISO 8601 string with an offset, or POSIX seconds within the years 1..9999.
  pose,       ///< {position, heading/bank/pitch in _deg or _rad}.
  poses,      ///< Array of poses, at most Limits::max_batch_points.
  positive,   ///< Finite number > 0.
  finite,     ///< Finite number.
  index,      ///< Integer >= 0.
  integer,    ///< Integer.
  string,     ///< String.
  object,     ///< JSON object (a scenario section, validated by planning's scenario reader).
};

/// Name of a kind in messages and docs ("point", "points", ...).
std::string_view to_string(ParamKind kind);

/// Whether a parameter must be given.
enum class ParamNeed {
  required,
  optional,
  one_of,  ///< Exactly one of the method's one_of parameters must be given.
};

struct ParamSpec {
  std::string_view key;
  ParamKind kind;
  ParamNeed need;
};

/// Where a method's work runs.
enum class MethodCost {
  fast,        ///< On the I/O thread that read it (work bounded by max_batch_points).
  slow,        ///< On the worker pool under the per-request time limit.
  slow_batch,  ///< Slow in its batch form (a parameter of kind `poses` given), else fast.
  slow_until_clearance_ready,  ///< Slow while CityServices::clearance_ready() is false.
};

namespace detail {
struct CallContext;  // protocol internals (method_table.hpp)
struct FastArgs;     // fast path internals (method_table.hpp)
}  // namespace detail

struct MethodSpec {
  std::string_view name;
  MethodCost cost;
  std::span<const ParamSpec> params;
  /// The method's work: reads the validated arguments, writes the result (internal).
  void (*handler)(detail::CallContext&);
  /// Non-null: the fast path (fast_path.cpp) may answer the plain shapes of this method;
  /// it writes the same bytes as the general path would (internal).
  bool (*fast_answer)(const detail::FastArgs&, std::string& out);
  /// One line for `helio query --help` and docs: the arguments of `helio query METHOD`.
  std::string_view query_usage;
};

/// Every method, in the order `hello` lists them.
std::span<const MethodSpec> method_table();
/// The method called `name`, or null.
const MethodSpec* find_method(std::string_view name);
/// The parameter `key` of `method`, or null.
const ParamSpec* find_param(const MethodSpec& method, std::string_view key);

}  // namespace helio::server
