#include "helio/mapping/json_reader.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace helio {
namespace {

std::string number_text(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

std::string join(const std::vector<std::string_view>& keys) {
  std::string list;
  for (const auto& k : keys) list += (list.empty() ? "" : ", ") + std::string(k);
  return list;
}

}  // namespace

nlohmann::json read_json_file(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(file.string() + ": cannot open file");
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    // e.what() carries "parse error at line L, column C".
    throw InputError(file.string() + ": malformed JSON: " + e.what());
  }
}

std::string JsonRange::describe() const {
  const bool lo_inf = std::isinf(lo), hi_inf = std::isinf(hi);
  if (lo_inf && hi_inf) return "finite";
  if (hi_inf) return std::string(lo_open ? "> " : ">= ") + number_text(lo);
  if (lo_inf) return std::string(hi_open ? "< " : "<= ") + number_text(hi);
  return std::string("in ") + (lo_open ? "(" : "[") + number_text(lo) + ", " + number_text(hi) +
         (hi_open ? ")" : "]");
}

JsonReader::JsonReader(const nlohmann::json& j, std::string source, std::string path,
                       std::vector<std::string_view> allowed)
    : j_(j), source_(std::move(source)), path_(std::move(path)), allowed_(std::move(allowed)) {
  if (!j_.is_object())
    throw InputError(source_ + ": " + (path_.empty() ? std::string("the document") : path_) +
                     ": must be an object");
  for (auto it = j_.begin(); it != j_.end(); ++it)
    if (std::find(allowed_.begin(), allowed_.end(), it.key()) == allowed_.end())
      throw InputError(where(it.key()) + ": unknown key (allowed: " + join(allowed_) + ")");
}

std::string JsonReader::path_of(std::string_view key) const {
  if (key.empty()) return path_;
  return path_.empty() ? std::string(key) : path_ + "." + std::string(key);
}

std::string JsonReader::where(std::string_view key) const {
  const std::string path = path_of(key);
  return path.empty() ? source_ : source_ + ": " + path;
}

bool JsonReader::has(std::string_view key) const {
  if (key.empty()) return true;  // the object itself (messages about it use key "")
  // A key the caller did not declare is a programming error, not an input error.
  if (std::find(allowed_.begin(), allowed_.end(), key) == allowed_.end())
    throw std::logic_error("JsonReader: key '" + std::string(key) + "' not declared for " +
                           where(""));
  return j_.contains(key);
}

const nlohmann::json* JsonReader::get(std::string_view key) const {
  return has(key) ? &j_.find(key).value() : nullptr;
}

const nlohmann::json& JsonReader::require(std::string_view key) const {
  if (!has(key)) input_error(key, "missing (required)");
  return j_.find(key).value();
}

void JsonReader::input_error(std::string_view key, const std::string& message) const {
  throw InputError(where(key) + ": " + message);
}

void JsonReader::range_error(std::string_view key, const std::string& message) const {
  throw RangeError(where(key) + ": " + message);
}

double JsonReader::number_at(std::string_view key) const {
  return json_number(j_.find(key).value(), source_, path_of(key));
}

bool JsonReader::read(std::string_view key, double& out, JsonRange range) const {
  if (!has(key)) return false;
  const double v = number_at(key);
  if (!range.contains(v))
    range_error(key, "must be " + range.describe() + " (got " + number_text(v) + ")");
  out = v;
  return true;
}

bool JsonReader::read(std::string_view key, std::string& out) const {
  const auto* v = get(key);
  if (!v) return false;
  if (!v->is_string()) input_error(key, "must be a string");
  out = v->get<std::string>();
  return true;
}

bool JsonReader::read(std::string_view key, bool& out) const {
  const auto* v = get(key);
  if (!v) return false;
  if (!v->is_boolean()) input_error(key, "must be true or false");
  out = v->get<bool>();
  return true;
}

bool JsonReader::read(std::string_view key, Eigen::Vector3d& out) const {
  const auto* v = get(key);
  if (!v) return false;
  out = json_vec3(*v, source_, path_of(key));
  return true;
}

JsonReader JsonReader::object(std::string_view key, std::vector<std::string_view> allowed) const {
  return JsonReader(require(key), source_, path_of(key), std::move(allowed));
}

const nlohmann::json& JsonReader::array(std::string_view key) const {
  const auto& v = require(key);
  if (!v.is_array()) input_error(key, "must be an array");
  return v;
}

double json_number(const nlohmann::json& j, const std::string& source, const std::string& path) {
  if (!j.is_number()) throw InputError(source + ": " + path + ": must be a number");
  const double v = j.get<double>();
  if (!std::isfinite(v)) throw RangeError(source + ": " + path + ": must be finite");
  return v;
}

Eigen::Vector3d json_vec3(const nlohmann::json& j, const std::string& source,
                          const std::string& path) {
  if (!j.is_array() || j.size() != 3)
    throw InputError(source + ": " + path + ": must be [x, y, z] (3 numbers)");
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i)
    v[i] = json_number(j[i], source, path + "[" + std::to_string(i) + "]");
  return v;
}

}  // namespace helio
