// ISO 8601 parsing/formatting and durations, against hand-computed POSIX times.
#include "helio/mapping/errors.hpp"
#include "helio/shadow/time.hpp"

#include <gtest/gtest.h>

#include <string>

using helio::RangeError;
using helio::shadow::format_iso8601;
using helio::shadow::parse_duration_s;
using helio::shadow::parse_iso8601;
using helio::shadow::UtcTime;

namespace {

// 2003-10-17T19:30:30Z by hand: 2000-01-01 is day 10957 after 1970-01-01; 2000..2002 add
// 366 + 365 + 365 = 1096 -> 2003-01-01 = day 12053; Jan..Sep 2003 have 273 days, so Oct 17 is
// day 12053 + 273 + 16 = 12342. 12342 * 86400 + 19*3600 + 30*60 + 30 = 1066419030.
// Cross-check with NREL SPA (Reda & Andreas 2004, Table A4.1): JD 2452930.312847 ->
// (JD - 2440587.5) * 86400 = 1066419030.0 (to the 0.1 s the table's JD resolves).
constexpr double kSpaExample = 1066419030.0;

std::string error_of(const std::string& text) {
  try {
    parse_iso8601(text);
  } catch (const RangeError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(Time, ParsesOffsetsAndSeparators) {
  EXPECT_DOUBLE_EQ(parse_iso8601("2003-10-17T12:30:30-07:00").unix_s, kSpaExample);
  EXPECT_DOUBLE_EQ(parse_iso8601("2003-10-17T19:30:30Z").unix_s, kSpaExample);
  EXPECT_DOUBLE_EQ(parse_iso8601("2003-10-17 19:30:30Z").unix_s, kSpaExample);
  EXPECT_DOUBLE_EQ(parse_iso8601("2003-10-17T12:30:30-0700").unix_s, kSpaExample);
  // +05:30: 19:30:30Z is 01:00:30 the next day in India.
  EXPECT_DOUBLE_EQ(parse_iso8601("2003-10-18T01:00:30+0530").unix_s, kSpaExample);
  EXPECT_DOUBLE_EQ(parse_iso8601("2003-10-18T01:00:30+05:30").unix_s, kSpaExample);
  // Minutes only, and fractional seconds.
  EXPECT_DOUBLE_EQ(parse_iso8601("2003-10-17T19:30Z").unix_s, kSpaExample - 30);
  EXPECT_NEAR(parse_iso8601("2003-10-17T19:30:30.25Z").unix_s, kSpaExample + 0.25, 1e-6);
  EXPECT_DOUBLE_EQ(parse_iso8601("1970-01-01T00:00:00Z").unix_s, 0.0);
  EXPECT_DOUBLE_EQ(parse_iso8601("1969-12-31T23:59:59Z").unix_s, -1.0);
}

TEST(Time, LeapDays) {
  // 2000 is a leap year (divisible by 400), 1900 is not, 2004 is.
  // 2000-02-29 = day 10957 + 31 + 28 = 11016.
  EXPECT_DOUBLE_EQ(parse_iso8601("2000-02-29T00:00:00Z").unix_s, 11016.0 * 86400);
  EXPECT_NO_THROW(parse_iso8601("2004-02-29T00:00:00Z"));
  EXPECT_THROW(parse_iso8601("1900-02-29T00:00:00Z"), RangeError);
  EXPECT_THROW(parse_iso8601("2003-02-29T00:00:00Z"), RangeError);
}

TEST(Time, MissingOffsetIsAnErrorNamingTheText) {
  const std::string msg = error_of("2003-10-17T12:30:30");
  EXPECT_NE(msg.find("2003-10-17T12:30:30"), std::string::npos) << msg;
  EXPECT_NE(msg.find("offset is required"), std::string::npos) << msg;
  EXPECT_NE(error_of("2003-10-17").find("offset"), std::string::npos);
}

TEST(Time, ZoneNamesAreRefused) {
  for (const char* text :
       {"2003-10-17T12:30:30 EST", "2003-10-17T12:30:30EST", "2003-10-17T12:30:30 Europe/Berlin"}) {
    const std::string msg = error_of(text);
    EXPECT_NE(msg.find("unknown time zone"), std::string::npos) << text << ": " << msg;
  }
}

TEST(Time, OutOfRangeFields) {
  EXPECT_NE(error_of("2003-13-01T00:00:00Z").find("month 13"), std::string::npos);
  EXPECT_NE(error_of("2003-10-17T25:00:00Z").find("hour 25"), std::string::npos);
  EXPECT_NE(error_of("2003-02-30T00:00:00Z").find("day 30"), std::string::npos);
  EXPECT_THROW(parse_iso8601("2003-10-17T12:60:00Z"), RangeError);
  EXPECT_THROW(parse_iso8601("2003-10-17T12:00:61Z"), RangeError);
  EXPECT_THROW(parse_iso8601("2003-00-17T12:00:00Z"), RangeError);
  EXPECT_THROW(parse_iso8601("2003-10-00T12:00:00Z"), RangeError);
  EXPECT_THROW(parse_iso8601("2003-10-17T12:00:00+24:00"), RangeError);
  EXPECT_THROW(parse_iso8601("2003-10-17T12:00:00Zjunk"), RangeError);
  EXPECT_THROW(parse_iso8601("03-10-17T12:00:00Z"), RangeError);
  EXPECT_THROW(parse_iso8601(""), RangeError);
}

TEST(Time, Formats) {
  EXPECT_EQ(format_iso8601(UtcTime{kSpaExample}), "2003-10-17T19:30:30Z");
  EXPECT_EQ(format_iso8601(UtcTime{kSpaExample + 0.25}), "2003-10-17T19:30:30.250Z");
  EXPECT_EQ(format_iso8601(UtcTime{-1.0}), "1969-12-31T23:59:59Z");
  EXPECT_EQ(format_iso8601(UtcTime{-0.5}), "1969-12-31T23:59:59.500Z");
  EXPECT_EQ(format_iso8601(UtcTime{11016.0 * 86400}), "2000-02-29T00:00:00Z");
  // Rounding to the millisecond carries into the next day.
  EXPECT_EQ(format_iso8601(UtcTime{86400.0 - 0.0001}), "1970-01-02T00:00:00Z");
  EXPECT_EQ(format_iso8601(parse_iso8601("2003-10-17T12:30:30-07:00")), "2003-10-17T19:30:30Z");
}

TEST(Time, Durations) {
  EXPECT_DOUBLE_EQ(parse_duration_s("15m"), 900);
  EXPECT_DOUBLE_EQ(parse_duration_s("900s"), 900);
  EXPECT_DOUBLE_EQ(parse_duration_s("1h"), 3600);
  EXPECT_DOUBLE_EQ(parse_duration_s("1h30m"), 5400);
  EXPECT_DOUBLE_EQ(parse_duration_s("1h30m15s"), 5415);
  EXPECT_DOUBLE_EQ(parse_duration_s("90"), 90);
  EXPECT_DOUBLE_EQ(parse_duration_s("1.5h"), 5400);
  EXPECT_DOUBLE_EQ(parse_duration_s("1d"), 86400);
  EXPECT_DOUBLE_EQ(parse_duration_s("PT15M"), 900);
  for (const char* bad : {"", "h", "15x", "-5m", "30m1h", "1h1h", "1h30", "abc", "1.5.3h"}) {
    EXPECT_THROW(parse_duration_s(bad), RangeError) << bad;
  }
}
