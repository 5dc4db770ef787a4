// One strict reader for JSON objects, used by every layer that reads parameters: the allowed
// keys are given up front (an unknown key is an InputError listing them), every read checks
// the type (InputError) and, where asked, the range (RangeError), and every message names the
// source and the field's full path, e.g.
//   scenario.json: vehicle.battery_capacity_j: must be > 0 (got -5)
#pragma once

#include "helio/mapping/errors.hpp"

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <concepts>
#include <filesystem>
#include <initializer_list>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

namespace helio {

/// An interval a number must lie in; each end open or closed, infinite when unbounded.
struct JsonRange {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = false, hi_open = false;

  static JsonRange any() { return {}; }
  static JsonRange positive() { return {0, std::numeric_limits<double>::infinity(), true, false}; }
  static JsonRange non_negative() { return {0, std::numeric_limits<double>::infinity()}; }
  static JsonRange closed(double lo, double hi) { return {lo, hi}; }
  static JsonRange open(double lo, double hi) { return {lo, hi, true, true}; }

  bool contains(double v) const {
    return (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
  }
  /// "> 0", ">= 0", "in [0.05, 10]", "in (0, 1000)".
  std::string describe() const;
};

/// Reads one JSON object. The object and the reader's strings must outlive it.
class JsonReader {
 public:
  /// `source` names the input (a file, "params"); `path` is the object's dotted path ("" for
  /// the root); `allowed` lists every key the object may have. Throws InputError when `j` is
  /// not an object or has a key not in `allowed`.
  JsonReader(const nlohmann::json& j, std::string source, std::string path,
             std::vector<std::string_view> allowed);

  const nlohmann::json& json() const { return j_; }
  const std::string& source() const { return source_; }
  /// Full path of a key: "mission.start" (the key alone at the root; "" = the object).
  std::string path_of(std::string_view key) const;
  /// "source: path.key", the prefix of every message about the key (key "": the object).
  std::string where(std::string_view key) const;

  bool has(std::string_view key) const;
  /// The value, or null when absent.
  const nlohmann::json* get(std::string_view key) const;
  /// The value; InputError "missing" when absent.
  const nlohmann::json& require(std::string_view key) const;

  /// Typed reads: absent keys leave `out` unchanged and return false.
  bool read(std::string_view key, double& out, JsonRange range = JsonRange::any()) const;
  bool read(std::string_view key, std::string& out) const;
  bool read(std::string_view key, bool& out) const;
  bool read(std::string_view key, Eigen::Vector3d& out) const;
  /// Integers (also written as 1e6): must be whole and within [lo, hi].
  template <std::integral T>
  bool read_integer(std::string_view key, T& out, long double lo = 0,
                    long double hi = static_cast<long double>(std::numeric_limits<T>::max())) const;
  /// A string that must be one of `names`; stores the matching value.
  template <class E>
  bool read_choice(std::string_view key, E& out,
                   std::initializer_list<std::pair<std::string_view, E>> names) const;

  /// The object under `key` (InputError when it is not an object).
  JsonReader object(std::string_view key, std::vector<std::string_view> allowed) const;
  /// The array under `key` (InputError when it is not an array).
  const nlohmann::json& array(std::string_view key) const;

  [[noreturn]] void input_error(std::string_view key, const std::string& message) const;
  [[noreturn]] void range_error(std::string_view key, const std::string& message) const;

 private:
  double number_at(std::string_view key) const;

  const nlohmann::json& j_;
  std::string source_, path_;
  std::vector<std::string_view> allowed_;
};

/// One key of a parameter object and how it is read into a T. A table of them is the object's
/// one definition: its allowed keys (keys_of) and its reads (read_fields) come from the same
/// rows, so a key cannot be allowed and never read, or read and not allowed.
template <class T>
struct JsonField {
  std::string_view key;
  void (*read)(const JsonReader& r, const JsonField& field, T& out);
  JsonRange range = JsonRange::any();  ///< For numbers: the interval the value must lie in.
};

template <class T>
std::vector<std::string_view> keys_of(const std::vector<JsonField<T>>& fields) {
  std::vector<std::string_view> keys;
  keys.reserve(fields.size());
  for (const auto& f : fields) keys.push_back(f.key);
  return keys;
}

/// Reads every field of the table that `r` holds into `out` (absent keys leave it unchanged).
template <class T>
void read_fields(const JsonReader& r, const std::vector<JsonField<T>>& fields, T& out) {
  for (const auto& f : fields) f.read(r, f, out);
}

/// The object under `key` of `parent`, when present, read by its field table.
template <class T>
void read_object(const JsonReader& parent, std::string_view key,
                 const std::vector<JsonField<T>>& fields, T& out) {
  if (parent.has(key)) read_fields(parent.object(key, keys_of(fields)), fields, out);
}

namespace detail {
template <class C, class M>
C class_of(M C::*);
}  // namespace detail

/// The class of a pointer to member: MemberClass<&Params::speed_mps> is Params.
template <auto Member>
using MemberClass = decltype(detail::class_of(Member));

/// The field that reads `key` into the member `Member`: a number within `range`, an integer
/// (whole and non-negative), a bool, a string or a vector, by the member's type:
/// json_field<&Params::speed_mps>("speed_mps", JsonRange::positive()).
template <auto Member>
JsonField<MemberClass<Member>> json_field(std::string_view key,
                                          JsonRange range = JsonRange::any()) {
  using C = MemberClass<Member>;
  return {key,
          [](const JsonReader& r, const JsonField<C>& f, C& out) {
            auto& value = out.*Member;
            using V = std::remove_cvref_t<decltype(value)>;
            if constexpr (std::is_same_v<V, double>)
              r.read(f.key, value, f.range);
            else if constexpr (std::is_integral_v<V> && !std::is_same_v<V, bool>)
              r.read_integer(f.key, value);
            else
              r.read(f.key, value);
          },
          range};
}

/// The field that reads the object under `key`, when present, into the member `Member` by the
/// field table `Fields`: object_field<&Scenario::sensor, kSensorFields>("sensor").
template <auto Member, const auto& Fields>
JsonField<MemberClass<Member>> object_field(std::string_view key) {
  return {key, [](const JsonReader& r, const JsonField<MemberClass<Member>>& f,
                  MemberClass<Member>& out) { read_object(r, f.key, Fields, out.*Member); }};
}

/// A JSON file parsed; InputError "FILE: cannot open file" or "FILE: malformed JSON: parse
/// error at line L, column C ...".
nlohmann::json read_json_file(const std::filesystem::path& file);

/// Readers for values that are not objects, named by their full path (e.g. "prisms[2].min").
double json_number(const nlohmann::json& j, const std::string& source, const std::string& path);
Eigen::Vector3d json_vec3(const nlohmann::json& j, const std::string& source,
                          const std::string& path);

template <std::integral T>
bool JsonReader::read_integer(std::string_view key, T& out, long double lo, long double hi) const {
  if (!has(key)) return false;
  const double v = number_at(key);
  if (v != static_cast<double>(static_cast<long long>(v)) || v < lo || v > hi)
    range_error(key, "must be an integer in [" + std::to_string(static_cast<long long>(lo)) + ", " +
                         std::to_string(static_cast<unsigned long long>(hi)) + "]");
  out = static_cast<T>(v);
  return true;
}

template <class E>
bool JsonReader::read_choice(std::string_view key, E& out,
                             std::initializer_list<std::pair<std::string_view, E>> names) const {
  std::string text;
  if (!read(key, text)) return false;
  std::string list;
  for (const auto& [name, value] : names) {
    if (name == text) {
      out = value;
      return true;
    }
    list += (list.empty() ? "\"" : ", \"") + std::string(name) + "\"";
  }
  range_error(key, "must be one of " + list + ", got \"" + text + "\"");
}

}  // namespace helio
