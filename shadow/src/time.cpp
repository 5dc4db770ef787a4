// ISO 8601 times with an offset and short durations. Civil-date arithmetic comes from
// <chrono> (year_month_day, sys_days); libstdc++ 12 has no chrono::parse, so the text is
// scanned by hand.
#include "helio/shadow/time.hpp"

#include "helio/mapping/errors.hpp"

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string_view>

namespace helio::shadow {
namespace {

bool is_digit(char c) { return c >= '0' && c <= '9'; }
bool is_alpha(char c) { return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z'); }

[[noreturn]] void fail_time(const std::string& text, const std::string& problem) {
  throw RangeError("time '" + text + "': " + problem);
}

/// Reads exactly n digits at pos, or fails naming `field`.
int read_digits(const std::string& text, std::size_t& pos, int n, const char* field) {
  int value = 0;
  for (int i = 0; i < n; ++i, ++pos) {
    if (pos >= text.size() || !is_digit(text[pos])) {
      fail_time(text, std::string("expected ") + std::to_string(n) + " digits for the " + field +
                          " (format YYYY-MM-DDThh:mm[:ss[.fff]]+hh:mm)");
    }
    value = value * 10 + (text[pos] - '0');
  }
  return value;
}

void expect_char(const std::string& text, std::size_t& pos, char c, const char* after) {
  if (pos >= text.size() || text[pos] != c) {
    fail_time(text, std::string("expected '") + c + "' after the " + after);
  }
  ++pos;
}

}  // namespace

UtcTime parse_iso8601(const std::string& text) {
  std::size_t pos = 0;
  const int year = read_digits(text, pos, 4, "year");
  expect_char(text, pos, '-', "year");
  const int month = read_digits(text, pos, 2, "month");
  expect_char(text, pos, '-', "month");
  const int day = read_digits(text, pos, 2, "day");
  if (pos >= text.size()) {
    fail_time(text, "a date alone is not a time; give hh:mm[:ss] and an offset (Z or +hh:mm)");
  }
  if (text[pos] != 'T' && text[pos] != 't' && text[pos] != ' ') {
    fail_time(text, "expected 'T' or a space between the date and the time");
  }
  ++pos;
  const int hour = read_digits(text, pos, 2, "hour");
  expect_char(text, pos, ':', "hour");
  const int minute = read_digits(text, pos, 2, "minute");
  double second = 0;
  if (pos < text.size() && text[pos] == ':') {
    ++pos;
    second = read_digits(text, pos, 2, "second");
    if (pos < text.size() && (text[pos] == '.' || text[pos] == ',')) {
      ++pos;
      double scale = 0.1;
      const std::size_t start = pos;
      while (pos < text.size() && is_digit(text[pos])) {
        second += (text[pos] - '0') * scale;
        scale *= 0.1;
        ++pos;
      }
      if (pos == start) fail_time(text, "expected digits after the decimal point of the seconds");
    }
  }

  // The offset. Local times without one are ambiguous (which zone? which DST rule?), so
  // they are refused rather than guessed.
  std::size_t zone_start = pos;
  while (zone_start < text.size() && text[zone_start] == ' ') ++zone_start;
  int offset_s = 0;
  if (zone_start >= text.size()) {
    fail_time(text, "no UTC offset; an offset is required (append Z or +hh:mm, e.g. -07:00)");
  }
  const char c = text[zone_start];
  if ((c == 'Z' || c == 'z') && zone_start == pos && zone_start + 1 == text.size()) {
    offset_s = 0;
  } else if ((c == '+' || c == '-') && zone_start == pos) {
    pos = zone_start + 1;
    const int oh = read_digits(text, pos, 2, "offset hours");
    int om = 0;
    if (pos < text.size()) {
      if (text[pos] == ':') ++pos;
      om = read_digits(text, pos, 2, "offset minutes");
    }
    if (pos != text.size()) fail_time(text, "unexpected text after the offset");
    if (oh > 23 || om > 59) fail_time(text, "offset out of range (at most +-23:59)");
    offset_s = (c == '-' ? -1 : 1) * (oh * 3600 + om * 60);
  } else if (is_alpha(c)) {
    fail_time(text, "unknown time zone '" + text.substr(zone_start) +
                        "'; zone names are not accepted, give Z or a numeric offset (+hh:mm)");
  } else {
    fail_time(text, "unexpected text '" + text.substr(zone_start) +
                        "' where the UTC offset (Z or +hh:mm) belongs");
  }

  using namespace std::chrono;
  if (month < 1 || month > 12) fail_time(text, "month " + std::to_string(month) + " out of 1..12");
  const year_month_day ymd{std::chrono::year{year}, std::chrono::month{unsigned(month)},
                           std::chrono::day{unsigned(day)}};
  if (!ymd.ok()) {
    fail_time(text, "day " + std::to_string(day) + " does not exist in " + std::to_string(year) +
                        "-" + (month < 10 ? "0" : "") + std::to_string(month));
  }
  if (hour > 23) fail_time(text, "hour " + std::to_string(hour) + " out of 0..23");
  if (minute > 59) fail_time(text, "minute " + std::to_string(minute) + " out of 0..59");
  if (second >= 60) {
    // POSIX time has no leap seconds: 23:59:60 cannot be represented.
    fail_time(text, "second out of 0..59 (leap seconds cannot be represented in POSIX time)");
  }
  const auto days = sys_days{ymd}.time_since_epoch().count();
  const double unix_s = double(days) * 86400.0 + hour * 3600.0 + minute * 60.0 + second - offset_s;
  return UtcTime{unix_s};
}

std::string format_iso8601(UtcTime t) {
  if (!std::isfinite(t.unix_s)) throw RangeError("format_iso8601: time is not finite");
  using namespace std::chrono;
  // Whole milliseconds, floored so that times before 1970 format correctly.
  const auto ms_total = static_cast<std::int64_t>(std::llround(t.unix_s * 1000.0));
  const std::int64_t day_ms = 86400000;
  std::int64_t days = ms_total / day_ms;
  std::int64_t rem = ms_total % day_ms;
  if (rem < 0) {
    rem += day_ms;
    --days;
  }
  const year_month_day ymd{sys_days{std::chrono::days{days}}};
  const int year = int(ymd.year());
  if (year < 0 || year > 9999) throw RangeError("format_iso8601: year outside 0000..9999");
  const int hh = int(rem / 3600000);
  const int mm = int(rem / 60000 % 60);
  const int ss = int(rem / 1000 % 60);
  const int ms = int(rem % 1000);
  char buf[40];
  if (ms == 0) {
    std::snprintf(buf, sizeof buf, "%04d-%02u-%02uT%02d:%02d:%02dZ", year, unsigned(ymd.month()),
                  unsigned(ymd.day()), hh, mm, ss);
  } else {
    std::snprintf(buf, sizeof buf, "%04d-%02u-%02uT%02d:%02d:%02d.%03dZ", year,
                  unsigned(ymd.month()), unsigned(ymd.day()), hh, mm, ss, ms);
  }
  return buf;
}

double parse_duration_s(const std::string& text) {
  auto fail = [&](const std::string& problem) -> void {
    throw RangeError("duration '" + text + "': " + problem +
                     " (examples: 90, 900s, 15m, 1h30m, PT15M)");
  };
  std::string_view s = text;
  if (s.empty()) fail("empty");
  // ISO 8601 "PT..." form: same components with upper-case units.
  if (s.size() > 2 && (s[0] == 'P' || s[0] == 'p') && (s[1] == 'T' || s[1] == 't')) {
    s.remove_prefix(2);
  }
  double total = 0;
  int last_rank = 99;  // units must come in decreasing order, each at most once
  std::size_t pos = 0;
  bool any = false;
  while (pos < s.size()) {
    const std::size_t start = pos;
    while (pos < s.size() && is_digit(s[pos])) ++pos;
    if (pos < s.size() && s[pos] == '.') {
      ++pos;
      while (pos < s.size() && is_digit(s[pos])) ++pos;
    }
    if (pos == start || (pos == start + 1 && s[start] == '.')) fail("expected a number");
    const double value = std::stod(std::string(s.substr(start, pos - start)));
    if (pos == s.size()) {
      if (any) fail("a unit (d, h, m or s) is needed after the last number");
      total = value;  // bare number: seconds
      any = true;
      break;
    }
    double unit = 0;
    int rank = 0;
    switch (s[pos]) {
      case 'd':
      case 'D':
        unit = 86400;
        rank = 4;
        break;
      case 'h':
      case 'H':
        unit = 3600;
        rank = 3;
        break;
      case 'm':
      case 'M':
        unit = 60;
        rank = 2;
        break;
      case 's':
      case 'S':
        unit = 1;
        rank = 1;
        break;
      default:
        fail(std::string("unknown unit '") + s[pos] + "'");
    }
    if (rank >= last_rank) fail("units must be in the order d, h, m, s and appear once each");
    last_rank = rank;
    total += value * unit;
    any = true;
    ++pos;
  }
  if (!any) fail("no number");
  if (!std::isfinite(total)) fail("not finite");
  return total;
}

}  // namespace helio::shadow
