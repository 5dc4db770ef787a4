// The Dispatcher's fast path: a strict scanner for
//   {"id":ID,"method":"sunlit"|"occupied","params":{"point":[x,y,z] | "points":[[x,y,z],...],
//    "time":"ISO 8601" | seconds},"jsonrpc":"2.0"}
// (members in any order, JSON whitespace anywhere). Replies are written as text in the form
// nlohmann::json::dump gives the general path (keys sorted: id, jsonrpc, result), so both
// paths answer byte for byte the same; tests/server/test_fast_path.cpp checks that.
#include "helio/server/fast_path.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/shadow/time.hpp"

#include <charconv>
#include <cstdint>
#include <cmath>
#include <vector>

namespace helio::server::detail {
namespace {

class Scanner {
 public:
  explicit Scanner(std::string_view s) : p_(s.data()), end_(s.data() + s.size()) {}

  void ws() {
    while (p_ < end_ && (*p_ == ' ' || *p_ == '\t' || *p_ == '\n' || *p_ == '\r')) ++p_;
  }
  bool eat(char c) {
    ws();
    if (p_ < end_ && *p_ == c) {
      ++p_;
      return true;
    }
    return false;
  }
  bool at_end() {
    ws();
    return p_ == end_;
  }
  /// A string of printable ASCII without escapes (anything else: not for the fast path).
  bool plain_string(std::string_view& out) {
    if (!eat('"')) return false;
    const char* b = p_;
    while (p_ < end_ && *p_ != '"') {
      const unsigned char c = static_cast<unsigned char>(*p_);
      if (c < 0x20 || c > 0x7e || c == '\\') return false;
      ++p_;
    }
    if (p_ == end_) return false;
    out = std::string_view(b, static_cast<std::size_t>(p_ - b));
    ++p_;
    return true;
  }
  /// A JSON number by the grammar -?(0|[1-9][0-9]*)(.[0-9]+)?([eE][+-]?[0-9]+)?, finite.
  /// One pass: validates and, for plain decimals of at most 15 significant digits, computes
  /// the value by Clinger's fast path (W. D. Clinger, "How to read floating point numbers
  /// accurately", PLDI 1990): m / 10^k with m < 2^53 and k <= 22 are exact doubles, so one
  /// IEEE division rounds correctly and gives the bits strtod (and nlohmann) give. Other
  /// numbers go to std::from_chars.
  bool number(double& out, std::string_view* text = nullptr, bool* integer = nullptr) {
    static constexpr double kPow10[] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                        1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                        1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
    ws();
    const char* b = p_;
    const char* q = p_;
    const bool negative = q < end_ && *q == '-';
    if (negative) ++q;
    if (q == end_) return false;
    std::uint64_t m = 0;
    int digits = 0, frac = 0;  // significant digits read into m; digits after the point
    if (*q == '0') {
      ++q;
    } else if (*q >= '1' && *q <= '9') {
      while (q < end_ && *q >= '0' && *q <= '9') {
        m = m * 10 + static_cast<std::uint64_t>(*q - '0');
        ++digits;
        ++q;
      }
    } else {
      return false;
    }
    bool is_int = true, simple = true;
    if (q < end_ && *q == '.') {
      is_int = false;
      ++q;
      const char* d = q;
      while (q < end_ && *q >= '0' && *q <= '9') {
        m = m * 10 + static_cast<std::uint64_t>(*q - '0');
        if (m != 0) ++digits;
        ++frac;
        ++q;
      }
      if (q == d) return false;
    }
    if (q < end_ && (*q == 'e' || *q == 'E')) {
      is_int = false;
      simple = false;
      ++q;
      if (q < end_ && (*q == '+' || *q == '-')) ++q;
      const char* d = q;
      while (q < end_ && *q >= '0' && *q <= '9') ++q;
      if (q == d) return false;
    }
    // digits <= 15 keeps m < 10^15 < 2^53; leading zeros after the point count in frac only
    // (frac <= 22 keeps 10^frac exact).
    if (simple && digits <= 15 && frac <= 22) {
      const double v = static_cast<double>(m) / kPow10[frac];
      out = negative ? -v : v;
    } else {
      const auto r = std::from_chars(b, q, out);
      if (r.ec != std::errc() || r.ptr != q || !std::isfinite(out)) return false;
    }
    p_ = q;
    if (text) *text = std::string_view(b, static_cast<std::size_t>(q - b));
    if (integer) *integer = is_int;
    return true;
  }
  bool point(Eigen::Vector3d& v) {
    return eat('[') && number(v.x()) && eat(',') && number(v.y()) && eat(',') && number(v.z()) &&
           eat(']');
  }

 private:
  const char* p_;
  const char* end_;
};

struct TimeCache {
  std::string text;
  shadow::UtcTime t;
  bool ok = false;
};

/// ISO 8601 parse with a one-entry cache per thread: load tests and planners send one time
/// for many requests.
bool parse_time(std::string_view s, shadow::UtcTime& out) {
  thread_local TimeCache cache;
  if (cache.ok && cache.text == s) {
    out = cache.t;
    return true;
  }
  try {
    cache.text.assign(s);
    cache.t = shadow::parse_iso8601(cache.text);
    cache.ok = true;
  } catch (const helio::Error&) {
    cache.ok = false;
    return false;
  }
  out = cache.t;
  return true;
}

}  // namespace

bool parse_json_number(std::string_view text, double& out) {
  Scanner s(text);
  return s.number(out) && s.at_end();
}

std::optional<std::string> fast_reply(std::string_view line, const shadow::Environment& env,
                                      std::size_t max_batch) {
  Scanner s(line);
  if (!s.eat('{')) return std::nullopt;
  std::string_view id_text, method;
  bool have_id = false, have_method = false, have_params = false, have_rpc = false;
  bool have_point = false, have_points = false, have_time = false;
  bool id_is_string = false;
  Eigen::Vector3d one;
  thread_local std::vector<Eigen::Vector3d> pts;
  pts.clear();
  shadow::UtcTime t;
  bool first = true;
  while (!s.eat('}')) {
    if (!first && !s.eat(',')) return std::nullopt;
    first = false;
    std::string_view key;
    if (!s.plain_string(key) || !s.eat(':')) return std::nullopt;
    if (key == "id" && !have_id) {
      have_id = true;
      double v;
      bool integer = false;
      if (s.plain_string(id_text)) {
        id_is_string = true;
      } else if (!s.number(v, &id_text, &integer) || !integer || id_text.size() > 15 ||
                 id_text == "-0") {
        return std::nullopt;  // nlohmann would print a non-integer id differently
      }
    } else if (key == "method" && !have_method) {
      have_method = true;
      if (!s.plain_string(method)) return std::nullopt;
    } else if (key == "jsonrpc" && !have_rpc) {
      have_rpc = true;
      std::string_view v;
      if (!s.plain_string(v) || v != "2.0") return std::nullopt;
    } else if (key == "params" && !have_params) {
      have_params = true;
      if (!s.eat('{')) return std::nullopt;
      bool pfirst = true;
      while (!s.eat('}')) {
        if (!pfirst && !s.eat(',')) return std::nullopt;
        pfirst = false;
        std::string_view pk;
        if (!s.plain_string(pk) || !s.eat(':')) return std::nullopt;
        if (pk == "point" && !have_point) {
          have_point = true;
          if (!s.point(one)) return std::nullopt;
        } else if (pk == "points" && !have_points) {
          have_points = true;
          if (!s.eat('[')) return std::nullopt;
          if (!s.eat(']')) {
            do {
              if (pts.size() >= max_batch) return std::nullopt;  // the error comes from the general path
              Eigen::Vector3d v;
              if (!s.point(v)) return std::nullopt;
              pts.push_back(v);
            } while (s.eat(','));
            if (!s.eat(']')) return std::nullopt;
          }
        } else if (pk == "time" && !have_time) {
          have_time = true;
          std::string_view ts;
          double v;
          if (s.plain_string(ts)) {
            if (!parse_time(ts, t)) return std::nullopt;
          } else if (s.number(v)) {
            t = shadow::UtcTime{v};
          } else {
            return std::nullopt;
          }
        } else {
          return std::nullopt;
        }
      }
    } else {
      return std::nullopt;
    }
  }
  if (!s.at_end() || !have_method || have_point == have_points) return std::nullopt;
  const bool sunlit = method == "sunlit";
  if (!sunlit && method != "occupied") return std::nullopt;
  if (sunlit != have_time) return std::nullopt;  // occupied takes no time; sunlit needs one

  std::string out;
  const std::size_t n = have_points ? pts.size() : 1;
  out.reserve(48 + id_text.size() + 6 * n);
  out += "{\"id\":";
  if (!have_id) out += "null";
  else if (id_is_string) (out += '"').append(id_text) += '"';
  else out += id_text;
  out += ",\"jsonrpc\":\"2.0\",\"result\":{\"";
  out += sunlit ? "sunlit\":" : "occupied\":";
  try {
    if (have_point) {
      out += (sunlit ? env.sunlit(one, t) : env.occupied(one)) ? "true" : "false";
    } else {
      out += '[';
      if (sunlit) {
        const std::vector<bool> lit = env.sunlit_batch(pts, t);
        if (lit.size() != pts.size()) return std::nullopt;
        for (std::size_t i = 0; i < lit.size(); ++i) {
          if (i) out += ',';
          out += lit[i] ? "true" : "false";
        }
      } else {
        const std::vector<bool> occ = env.occupied_batch(pts);
        if (occ.size() != pts.size()) return std::nullopt;
        for (std::size_t i = 0; i < occ.size(); ++i) {
          if (i) out += ',';
          out += occ[i] ? "true" : "false";
        }
      }
      out += ']';
    }
  } catch (...) {
    return std::nullopt;  // the general path reports the error
  }
  out += "}}";
  return out;
}

}  // namespace helio::server::detail
