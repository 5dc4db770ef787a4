// Sun position against published NREL SPA values, physical properties, the cache and the CLI.
//
// Sources of the expected values (independent of this code):
//  [SPA]  Reda & Andreas (2004), "Solar position algorithm for solar radiation applications",
//         Solar Energy 76(5) 577-589, Table A4.1 (Golden, CO example); the same values are in
//         pvlib-python pvlib/tests/test_spa.py (e0 = 39.872046, e = 39.888378,
//         theta = 50.11162, Phi = 194.340241) and pvlib/tests/test_solarposition.py
//         (_expected_solpos_df, expected_solpos_multi).
//  [CHAIN] ERFA called directly below through the equinox-based chain (Greenwich apparent
//         sidereal time, true equator and equinox of date, aberration and parallax by hand),
//         not sun.cpp's CIO-based chain (Earth rotation angle, CIP X/Y, eraApco/eraAtioq).
//  [CALC] NREL SPA web calculator rise/transit/set times quoted in pvlib-python
//         pvlib/tests/test_solarposition.py (test_sun_rise_set_transit_spa,
//         expected_rise_set_spa): (-35, 0) on 1996-07-05 and 2004-12-04, Golden CO on
//         2015-01-02 and 2015-08-02.
//
// Refraction: SPA uses a Bennett/Saemundsson-type formula (its eq. 42, with P/1010 and
// 283/(273+T) scaling); ERFA uses its own model (eraRefco + eraAtioq). So the published
// refracted zenith is compared with a separate, documented tolerance; the geometric zenith
// (90 - e0) is compared at 0.001 deg.
#include "helio/mapping/errors.hpp"
#include "helio/mapping/units.hpp"
#include "helio/shadow/sun.hpp"
#include "helio/shadow/time.hpp"
#include "support/cli.hpp"

#include <erfa.h>
#include <erfam.h>
#include <gtest/gtest.h>
#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include <array>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <string>

using namespace helio::shadow;
using helio::deg_to_rad;
using helio::rad_to_deg;
using helio::RangeError;

namespace {

double deg(double rad) { return rad_to_deg(rad); }

// Golden, CO (the SPA example site).
constexpr double kGoldenLat = 39.742476;
constexpr double kGoldenLon = -105.1786;
constexpr double kGoldenHeight = 1830.14;

Atmosphere spa_atmosphere() {
  Atmosphere a;
  a.pressure_hpa = 820;
  a.temperature_c = 11;
  return a;
}

/// Agreement with NREL SPA claimed in docs/solar.md, degrees (geometric position).
constexpr double kAzimuthTolDeg = 0.0002;
constexpr double kZenithTolDeg = 0.0001;

/// Signed difference of two azimuths in degrees, in (-180, 180].
double az_diff(double a_deg, double b_deg) {
  double d = std::fmod(a_deg - b_deg, 360.0);
  if (d > 180) d -= 360;
  if (d <= -180) d += 360;
  return d;
}

}  // namespace

// [SPA] Table A4.1: 2003-10-17 12:30:30 at UTC-7; delta T 67 s, dut1 0. ERFA here uses
// TT-UTC = 64.184 s from its leap-second table: the 2.8 s difference in delta T moves the sun
// by ~0.1 arcsec, far below the tolerance.
TEST(Sun, SpaTableA41) {
  const auto s = sun_position(kGoldenLat, kGoldenLon, kGoldenHeight,
                              parse_iso8601("2003-10-17T12:30:30-07:00"), spa_atmosphere());
  // Tolerances: docs/solar.md's accuracy claim (SPA itself states +-0.0003 deg).
  EXPECT_NEAR(deg(s.azimuth_rad), 194.340241, kAzimuthTolDeg);
  EXPECT_NEAR(deg(s.zenith_rad), 90.0 - 39.872046, kZenithTolDeg);  // geometric (SPA's e0)
  // Refracted: SPA 50.11162 with its own refraction (de = 0.016332 deg). ERFA's model gives
  // about 0.0156 deg here, so the refracted zenith differs by ~0.0007 deg through the
  // refraction model alone; it still fits the 0.001 deg budget (margin noted in docs/solar.md).
  EXPECT_NEAR(deg(s.apparent_zenith_rad), 50.11162, 0.001);
  EXPECT_GT(s.zenith_rad, s.apparent_zenith_rad);  // refraction lifts the sun
  EXPECT_TRUE(s.above_horizon());
}

// [SPA] via pvlib expected_solpos_multi: the next day, same clock time and atmosphere.
TEST(Sun, SpaNextDay) {
  const auto s = sun_position(kGoldenLat, kGoldenLon, kGoldenHeight,
                              parse_iso8601("2003-10-18T12:30:30-07:00"), spa_atmosphere());
  EXPECT_NEAR(deg(s.azimuth_rad), 194.311132, kAzimuthTolDeg);
  EXPECT_NEAR(90.0 - deg(s.zenith_rad), 39.505196, kZenithTolDeg);
  EXPECT_NEAR(deg(s.apparent_zenith_rad), 50.478260, 0.001);  // refraction model, see above
}

// [CALC] sunrise/sunset: SPA defines them as the instant the sun's centre is at geometric
// (unrefracted) elevation h0' = -0.8333 deg (34' refraction + 16' semidiameter). At transit the
// sun crosses the meridian: azimuth 0 (sun north of the site) or 180 (south). Published times
// are rounded to 1 s; near the horizon the elevation changes by at most ~0.004 deg/s at these
// sites, near transit the azimuth by < 0.02 deg/s, so the tolerances below are ~2-5 s of time.
struct RiseSetRow {
  const char* label;
  double lat, lon, height;
  const char* sunrise;  ///< nullptr: not checked (see the row's comment)
  const char* transit;  ///< nullptr: not published
  const char* sunset;
  double transit_azimuth_deg;
  double azimuth_tol_deg;
  double elevation_tol_deg;
};

TEST(Sun, PublishedRiseTransitSet) {
  const std::array<RiseSetRow, 8> rows{{
      // [CALC] Southern hemisphere, austral winter and summer (sun north of the site at noon).
      {"(-35,0) 1996-07-05", -35.0, 0.0, 0.0, "1996-07-05T07:08:15Z", "1996-07-05T12:04:36Z",
       "1996-07-05T17:01:04Z", 0.0, 0.02, 0.02},
      {"(-35,0) 2004-12-04", -35.0, 0.0, 0.0, "2004-12-04T04:38:57Z", "2004-12-04T11:50:22Z",
       "2004-12-04T19:02:03Z", 0.0, 0.05, 0.02},
      // [CALC] Golden, CO, winter and summer (MST = UTC-7).
      {"Golden 2015-01-02", kGoldenLat, kGoldenLon, kGoldenHeight, "2015-01-02T07:21:55-07:00",
       "2015-01-02T12:04:45-07:00", "2015-01-02T16:47:43-07:00", 180.0, 0.02, 0.02},
      // The published sunset 19:13:58 is not used: it puts the sun 0.19 deg (65 s) above
      // h0' and disagrees with USNO (row below: 19:10 at 39 N 105 W, where this code gives
      // 19:10:29). Probably (our reading, not verified in SPA's code) because it falls after
      // 0h UTC of the next day and SPA's rise/set interpolation then uses the previous day's
      // declination, which changes by 0.25 deg/day in August; sunrise and transit agree.
      {"Golden 2015-08-02", kGoldenLat, kGoldenLon, kGoldenHeight, "2015-08-02T05:00:27-07:00",
       "2015-08-02T12:06:58-07:00", nullptr, 180.0, 0.05, 0.02},
      // USNO rise/set for 39 N, 105 W in MST, quoted in pvlib/tests/test_spa.py
      // (test_transit_sunrise_sunset). Minute resolution: +-30 s is up to ~0.1 deg of elevation.
      {"USNO 2015-01-02", 39.0, -105.0, 0.0, "2015-01-02T07:19:00-07:00", nullptr,
       "2015-01-02T16:49:00-07:00", 0, 0, 0.1},
      {"USNO 2015-04-02", 39.0, -105.0, 0.0, "2015-04-02T05:43:00-07:00", nullptr,
       "2015-04-02T18:24:00-07:00", 0, 0, 0.1},
      {"USNO 2015-08-02", 39.0, -105.0, 0.0, "2015-08-02T05:01:00-07:00", nullptr,
       "2015-08-02T19:10:00-07:00", 0, 0, 0.1},
      {"USNO 2015-12-02", 39.0, -105.0, 0.0, "2015-12-02T07:01:00-07:00", nullptr,
       "2015-12-02T16:38:00-07:00", 0, 0, 0.1},
  }};
  Atmosphere none;
  none.refraction = false;
  for (const auto& r : rows) {
    SCOPED_TRACE(r.label);
    for (const char* t : {r.sunrise, r.sunset}) {
      if (t == nullptr) continue;
      const auto s = sun_position(r.lat, r.lon, r.height, parse_iso8601(t), none);
      EXPECT_NEAR(90.0 - deg(s.zenith_rad), -0.8333, r.elevation_tol_deg) << t;
    }
    if (r.transit != nullptr) {
      const auto s = sun_position(r.lat, r.lon, r.height, parse_iso8601(r.transit), none);
      EXPECT_NEAR(az_diff(deg(s.azimuth_rad), r.transit_azimuth_deg), 0.0, r.azimuth_tol_deg);
    }
  }
}

// Property: at local solar noon (the meridian crossing) the sun is due south of a site north
// of the subsolar point, and its geometric zenith equals latitude minus declination. On
// 2021-06-21 (solstice at 03:32 UTC) the declination at noon equals the obliquity of the
// ecliptic, 23.4364 deg (IAU 2006 for 2021), to within 1e-4 deg.
TEST(Sun, SolarNoonIsDueSouthAtLatitudeMinusDeclination) {
  const double lat = 50.0, lon = 10.0;
  Atmosphere none;
  none.refraction = false;
  // Bisection on the azimuth crossing 180 deg between 10:00 and 12:30 UTC.
  double lo = parse_iso8601("2021-06-21T10:00:00Z").unix_s;
  double hi = parse_iso8601("2021-06-21T12:30:00Z").unix_s;
  auto az = [&](double t) { return deg(sun_position(lat, lon, 0, UtcTime{t}, none).azimuth_rad); };
  ASSERT_LT(az(lo), 180.0);
  ASSERT_GT(az(hi), 180.0);
  for (int i = 0; i < 40; ++i) {
    const double mid = 0.5 * (lo + hi);
    (az(mid) < 180.0 ? lo : hi) = mid;
  }
  const auto noon = sun_position(lat, lon, 0, UtcTime{lo}, none);
  EXPECT_NEAR(deg(noon.zenith_rad), lat - 23.4364, 0.002);
  // The elevation is at its maximum there.
  const auto before = sun_position(lat, lon, 0, UtcTime{lo - 600}, none);
  const auto after = sun_position(lat, lon, 0, UtcTime{lo + 600}, none);
  EXPECT_GT(before.zenith_rad, noon.zenith_rad);
  EXPECT_GT(after.zenith_rad, noon.zenith_rad);
  // Mean solar noon at 10 E is 11:20 UTC; the equation of time on June 21 is about -1.7 min,
  // so the true noon falls near 11:22 UTC.
  EXPECT_NEAR(lo, parse_iso8601("2021-06-21T11:21:40Z").unix_s, 90.0);
}

// Property: at local midnight at mid-latitude the sun is below the horizon; at lower
// culmination its elevation is lat + decl - 90 = 45 + 23.44 - 90 = -21.56 deg.
TEST(Sun, BelowHorizonAtLocalMidnight) {
  const auto s = sun_position(45.0, 0.0, 0.0, parse_iso8601("2021-06-21T00:00:00Z"));
  EXPECT_FALSE(s.above_horizon());
  EXPECT_LT(s.direction_enu.z(), 0.0);
  EXPECT_NEAR(90.0 - deg(s.zenith_rad), 45.0 + 23.4364 - 90.0, 0.05);
  EXPECT_NEAR(az_diff(deg(s.azimuth_rad), 0.0), 0.0, 1.0);  // due north
  // Same for the southern winter at -45.
  const auto w = sun_position(-45.0, 0.0, 0.0, parse_iso8601("2021-06-21T00:00:00Z"));
  EXPECT_FALSE(w.above_horizon());
  EXPECT_NEAR(90.0 - deg(w.zenith_rad), -90.0 + 45.0 - 23.4364, 0.05);
}

TEST(Sun, DirectionEnuUsesApparentOrGeometricZenith) {
  const UtcTime t = parse_iso8601("2003-10-17T12:30:30-07:00");
  Atmosphere a = spa_atmosphere();
  const auto r = sun_position(kGoldenLat, kGoldenLon, kGoldenHeight, t, a);
  a.refraction = false;
  const auto g = sun_position(kGoldenLat, kGoldenLon, kGoldenHeight, t, a);
  EXPECT_NEAR(r.direction_enu.norm(), 1.0, 1e-12);
  // (sin az sin z, cos az sin z, cos z)
  EXPECT_NEAR(r.direction_enu.x(), std::sin(r.azimuth_rad) * std::sin(r.apparent_zenith_rad),
              1e-12);
  EXPECT_NEAR(r.direction_enu.y(), std::cos(r.azimuth_rad) * std::sin(r.apparent_zenith_rad),
              1e-12);
  EXPECT_NEAR(r.direction_enu.z(), std::cos(r.apparent_zenith_rad), 1e-12);
  EXPECT_NEAR(g.direction_enu.z(), std::cos(g.zenith_rad), 1e-12);
  // Sun south-south-west in the afternoon: x (east) < 0, y (north) < 0.
  EXPECT_LT(r.direction_enu.x(), 0);
  EXPECT_LT(r.direction_enu.y(), 0);
  // Pressure 0 means no refraction at all.
  Atmosphere vacuum;
  vacuum.pressure_hpa = 0;
  const auto v = sun_position(kGoldenLat, kGoldenLon, kGoldenHeight, t, vacuum);
  EXPECT_DOUBLE_EQ(v.apparent_zenith_rad, v.zenith_rad);
  EXPECT_NEAR(v.zenith_rad, g.zenith_rad, 1e-12);
}

TEST(Sun, InputChecksNameTheValue) {
  const UtcTime t{1.0e9};
  auto message = [&](double lat, double lon, double h) -> std::string {
    try {
      sun_position(lat, lon, h, t);
    } catch (const RangeError& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(message(91, 0, 0).find("91"), std::string::npos);
  EXPECT_NE(message(-90.5, 0, 0).find("-90.5"), std::string::npos);
  EXPECT_NE(message(0, 360, 0).find("360"), std::string::npos);
  EXPECT_NE(message(0, -180.5, 0).find("-180.5"), std::string::npos);
  EXPECT_NE(message(0, 0, 100001).find("100001"), std::string::npos);
  EXPECT_NE(message(0, 0, -501).find("-501"), std::string::npos);
  EXPECT_NE(message(std::nan(""), 0, 0).find("latitude"), std::string::npos);
  EXPECT_THROW(sun_position(0, 0, 0, UtcTime{std::nan("")}), RangeError);
  // Huge times (found by the fuzzer through the server's "time": 1e300) are refused, not
  // converted to a day count that overflows.
  EXPECT_THROW(sun_position(0, 0, 0, UtcTime{1e300}), RangeError);
  EXPECT_THROW(sun_position(0, 0, 0, UtcTime{-1e12}), RangeError);
  Atmosphere bad;
  bad.relative_humidity = 2;
  EXPECT_THROW(sun_position(0, 0, 0, t, bad), RangeError);
}

namespace {

/// Geometric (unrefracted) topocentric azimuth and elevation, degrees.
struct AzEl {
  double azimuth_deg, elevation_deg;
};

/// [CHAIN] The Sun seen from a WGS84 site at POSIX time unix_s, dut1 = 0, polar motion 0,
/// through the equinox-based chain: Earth ephemeris (eraEpv00), Sun at the emission time,
/// observer position and rotation velocity from Greenwich apparent sidereal time
/// (eraGst06a) and the true-of-date frame (eraPnm06a), parallax, first-order aberration with
/// the observer's barycentric velocity, then hour angle and declination to azimuth and
/// elevation by spherical trigonometry about the ellipsoid normal.
AzEl reference_sun(double lat_deg, double lon_deg, double height_m, double unix_s) {
  using Eigen::Vector3d;
  constexpr double kUnixEpochJd = 2440587.5;
  constexpr double kEarthRotationRadPerS =
      2 * std::numbers::pi * 1.00273781191135448 / ERFA_DAYSEC;  // ERA rate (IERS 2010)
  const double utc1 = kUnixEpochJd, utc2 = unix_s / ERFA_DAYSEC;
  double tai1 = 0, tai2 = 0, tt1 = 0, tt2 = 0;
  EXPECT_GE(eraUtctai(utc1, utc2, &tai1, &tai2), 0);
  eraTaitt(tai1, tai2, &tt1, &tt2);
  double pvh[2][3], pvb[2][3];
  eraEpv00(tt1, tt2, pvh, pvb);
  double rnpb[3][3];
  eraPnm06a(tt1, tt2, rnpb);
  Eigen::Matrix3d npb;  // GCRS -> true equator and equinox of date
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) npb(i, j) = rnpb[i][j];
  const double gast = eraGst06a(utc1, utc2, tt1, tt2);  // UT1 = UTC
  const double lon = deg_to_rad(lon_deg), lat = deg_to_rad(lat_deg);
  double itrs[3];
  eraGd2gc(ERFA_WGS84, lon, lat, height_m, itrs);
  const double cg = std::cos(gast), sg = std::sin(gast);
  const Vector3d r_tod(cg * itrs[0] - sg * itrs[1], sg * itrs[0] + cg * itrs[1], itrs[2]);
  const Vector3d v_tod = kEarthRotationRadPerS * Vector3d(-r_tod.y(), r_tod.x(), 0);
  const Vector3d r_obs = npb.transpose() * r_tod, v_obs = npb.transpose() * v_tod;
  // Geocentric Sun (metres, BCRS axes), taken at the emission time t - tau.
  const Vector3d earth_helio(pvh[0][0], pvh[0][1], pvh[0][2]);
  const Vector3d sun_bary_v(pvb[1][0] - pvh[1][0], pvb[1][1] - pvh[1][1], pvb[1][2] - pvh[1][2]);
  const double tau_days = earth_helio.norm() * ERFA_AULT / ERFA_DAYSEC;
  const Vector3d sun = (-earth_helio - sun_bary_v * tau_days) * ERFA_DAU - r_obs;
  const Vector3d v_earth = Vector3d(pvb[1][0], pvb[1][1], pvb[1][2]) * ERFA_DAU / ERFA_DAYSEC;
  const Vector3d beta = (v_earth + v_obs) / ERFA_CMPS;
  Vector3d u = sun.normalized();
  u = (u + beta - u.dot(beta) * u).normalized();  // aberration, first order in v/c
  const Vector3d tod = npb * u;
  const double ra = std::atan2(tod.y(), tod.x()), dec = std::asin(tod.z());
  const double ha = gast + lon - ra;
  const double el =
      std::asin(std::sin(lat) * std::sin(dec) + std::cos(lat) * std::cos(dec) * std::cos(ha));
  double az =
      std::atan2(-std::cos(dec) * std::sin(ha),
                 std::sin(dec) * std::cos(lat) - std::cos(dec) * std::cos(ha) * std::sin(lat));
  if (az < 0) az += 2 * std::numbers::pi;
  return {rad_to_deg(az), rad_to_deg(el)};
}

/// Agreement with [CHAIN] claimed in docs/solar.md, degrees.
constexpr double kChainTolDeg = 1e-5;

/// Differences to [CHAIN]: azimuth, elevation, and the angle between the two directions on
/// the sky (the azimuth alone is ill-conditioned near the zenith), degrees.
struct ChainDiff {
  double azimuth_deg, elevation_deg, separation_deg;
};

Eigen::Vector3d enu(double azimuth_deg, double elevation_deg) {
  const double a = deg_to_rad(azimuth_deg), e = deg_to_rad(elevation_deg);
  return {std::sin(a) * std::cos(e), std::cos(a) * std::cos(e), std::sin(e)};
}

ChainDiff chain_difference(double lat, double lon, double h, UtcTime t) {
  Atmosphere none;
  none.refraction = false;
  const SunPosition s = sun_position(lat, lon, h, t, none);
  const AzEl r = reference_sun(lat, lon, h, t.unix_s);
  const Eigen::Vector3d a = s.direction_enu, b = enu(r.azimuth_deg, r.elevation_deg);
  return {az_diff(deg(s.azimuth_rad), r.azimuth_deg), 90.0 - deg(s.zenith_rad) - r.elevation_deg,
          deg(std::atan2(a.cross(b).norm(), a.dot(b)))};
}

}  // namespace

// [CHAIN] over random sites and times 1972-2100 (UTC with SI seconds and leap seconds; in
// 1960-1972 UTC ran at an offset rate and POSIX seconds do not map onto it exactly, which
// moves the two chains' times apart by milliseconds): they agree to kChainTolDeg.
TEST(Sun, AgreesWithEquinoxBasedErfaChain) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> lat(-89.9, 89.9), lon(-180, 180), h(-100, 5000);
  std::uniform_real_distribution<double> t(63072000.0, 4102444800.0);  // 1972 .. 2100
  double worst_az = 0, worst_el = 0, worst_sep = 0;
  for (int i = 0; i < 300; ++i) {
    const ChainDiff d = chain_difference(lat(rng), lon(rng), h(rng), UtcTime{t(rng)});
    worst_el = std::max(worst_el, std::abs(d.elevation_deg));
    worst_az = std::max(worst_az, std::abs(d.azimuth_deg));
    worst_sep = std::max(worst_sep, d.separation_deg);
  }
  std::printf("ERFA chains, max difference, deg: on the sky %.2e, elevation %.2e, azimuth %.2e\n",
              worst_sep, worst_el, worst_az);
  EXPECT_LT(worst_sep, kChainTolDeg);
  EXPECT_LT(worst_el, kChainTolDeg);
}

// At the poles the elevation is the Sun's topocentric declination and does not depend on the
// longitude; the azimuth is measured from the meridian of the given longitude, as in the
// reference. Checked on both sides of the June solstice and the December solstice.
TEST(Sun, PolesAgreeWithTheReferenceChain) {
  for (const char* time :
       {"2021-06-21T03:32:00Z", "2021-12-21T15:59:00Z", "2024-03-20T03:06:00Z"}) {
    const UtcTime t = parse_iso8601(time);
    for (double lat : {90.0, -90.0}) {
      for (double lon : {0.0, 123.4, -180.0, 359.9}) {
        SCOPED_TRACE(std::string(time) + " lat " + std::to_string(lat) + " lon " +
                     std::to_string(lon));
        const ChainDiff d = chain_difference(lat, lon, 0, t);
        EXPECT_LT(std::abs(d.elevation_deg), kChainTolDeg);
        EXPECT_LT(std::abs(d.azimuth_deg), kChainTolDeg);
        EXPECT_LT(d.separation_deg, kChainTolDeg);
      }
      // The same elevation whatever the longitude.
      Atmosphere none;
      none.refraction = false;
      EXPECT_NEAR(sun_position(lat, 0, 0, t, none).zenith_rad,
                  sun_position(lat, 200, 0, t, none).zenith_rad, deg_to_rad(kChainTolDeg));
    }
  }
  // Published values: at the June solstice, 2021-06-21 03:32 UTC (USNO), the Sun's apparent
  // declination is the true obliquity: IAU 2006 mean obliquity 84381.406" - 46.836769" T
  // (T = 0.2147 centuries) = 23.43649 deg, plus the principal nutation term 9.2052" cos(Omega)
  // (Omega = 125.04452 - 1934.136261 T = 69.8 deg) = 0.00088 deg. Seen from the north pole the
  // elevation is that declination minus the parallax 8.794" cos(23.4 deg) = 0.00224 deg:
  // 23.43513 deg (smaller nutation terms and the Sun's ecliptic latitude are below 1").
  Atmosphere none;
  none.refraction = false;
  const auto s = sun_position(90, 0, 0, parse_iso8601("2021-06-21T03:32:00Z"), none);
  EXPECT_NEAR(90.0 - deg(s.zenith_rad), 23.43513, 0.001);
}

// Either side of the antimeridian (180 E = 180 W) and longitudes given as 0..360.
TEST(Sun, AntimeridianAgreesWithTheReferenceChain) {
  const UtcTime t = parse_iso8601("2022-01-15T23:40:00Z");  // local noon near 180
  for (double lon : {179.9999, 180.0, -180.0, -179.9999, 180.0001, 359.9999}) {
    SCOPED_TRACE(lon);
    const ChainDiff d = chain_difference(-17.0, lon, 10, t);
    EXPECT_LT(std::abs(d.elevation_deg), kChainTolDeg);
    EXPECT_LT(std::abs(d.azimuth_deg), kChainTolDeg);
  }
  Atmosphere none;
  none.refraction = false;
  const auto east = sun_position(-17.0, 180.0, 10, t, none);
  const auto west = sun_position(-17.0, -180.0, 10, t, none);
  EXPECT_NEAR(east.zenith_rad, west.zenith_rad, 1e-12);
  EXPECT_NEAR(east.azimuth_rad, west.azimuth_rad, 1e-12);
}

// The ends of the accepted time range, years 0001 and 9999: the same chain agreement.
TEST(Sun, YearsOneAndNineThousandNineHundredNinetyNineAgreeWithTheReferenceChain) {
  for (const char* time :
       {"9999-12-31T12:00:00Z", "9999-06-01T06:30:00Z", "0001-01-01T12:00:00Z"}) {
    SCOPED_TRACE(time);
    const ChainDiff d = chain_difference(48.0, 11.0, 500, parse_iso8601(time));
    EXPECT_LT(std::abs(d.elevation_deg), kChainTolDeg);
    EXPECT_LT(std::abs(d.azimuth_deg), kChainTolDeg);
  }
}

// The cache agrees with the direct chain between its slots (its only job).
TEST(Sun, CacheInterpolatesBetweenSlots) {
  const UtcTime start = parse_iso8601("2021-06-21T00:00:00Z");
  const Atmosphere atm = standard_atmosphere(200);
  SunCache cache(52.52, 13.40, 200, start, 60.0, 24 * 60 + 1, atm);
  EXPECT_EQ(cache.size(), 24u * 60u + 1u);
  double worst_az = 0, worst_zen = 0, worst_app = 0;
  for (int i = 0; i < 24 * 60; i += 13) {
    const UtcTime t{start.unix_s + i * 60.0 + 23.7};
    const auto exact = sun_position(52.52, 13.40, 200, t, atm);
    const auto interp = cache.at(t);
    if (exact.zenith_rad < deg_to_rad(89)) {
      worst_az =
          std::max(worst_az, std::abs(az_diff(deg(exact.azimuth_rad), deg(interp.azimuth_rad))));
    }
    worst_zen = std::max(worst_zen, std::abs(deg(exact.zenith_rad - interp.zenith_rad)));
    worst_app =
        std::max(worst_app, std::abs(deg(exact.apparent_zenith_rad - interp.apparent_zenith_rad)));
  }
  EXPECT_LT(worst_az, 1e-4);
  EXPECT_LT(worst_zen, 1e-4);
  std::printf("cache max error, deg: azimuth %.2e zenith %.2e apparent %.2e\n", worst_az, worst_zen,
              worst_app);
  EXPECT_LT(worst_app, 1e-3);  // refraction bends sharply at the horizon
  EXPECT_EQ(cache.slot(10).zenith_rad, cache.at(cache.time(10)).zenith_rad);
  EXPECT_THROW(cache.at(UtcTime{start.unix_s - 1}), RangeError);
  EXPECT_THROW(SunCache(0, 0, 0, start, 0.0, 10), RangeError);
  EXPECT_THROW(SunCache(0, 0, 0, start, 60.0, 1), RangeError);
}

namespace {

using helio::test::CliRun;
using helio::test::run_cli;

}  // namespace

TEST(SunCli, SpaExampleAsJson) {
  const CliRun r = run_cli(
      "sun --lat 39.742476 --lon=-105.1786 --time 2003-10-17T12:30:30-07:00 --height 1830.14 "
      "--pressure 820 --temperature 11 --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_NEAR(j.at("azimuth_deg").get<double>(), 194.340241, 0.001);
  EXPECT_NEAR(j.at("zenith_deg").get<double>(), 90.0 - 39.872046, 0.001);
  EXPECT_NEAR(j.at("elevation_deg").get<double>(), 39.872046, 0.001);
  EXPECT_NEAR(j.at("apparent_zenith_deg").get<double>(), 50.11162, 0.001);
  EXPECT_NEAR(j.at("apparent_elevation_deg").get<double>(), 39.888378, 0.001);
}

TEST(SunCli, PlainTextLines) {
  const CliRun r = run_cli("sun --lat 39.742476 --lon=-105.1786 --time 2003-10-17T19:30:30Z");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("azimuth_deg: 194.34"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("apparent_elevation_deg: "), std::string::npos) << r.output;
}

TEST(SunCli, TimeWithoutOffsetFails) {
  const CliRun r = run_cli("sun --lat 39.74 --lon=-105.18 --time 2003-10-17T12:30:30");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("offset"), std::string::npos) << r.output;
}

TEST(SunCli, BadLatitudeFails) {
  const CliRun r = run_cli("sun --lat 95 --lon 0 --time 2003-10-17T12:30:30Z");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("latitude 95"), std::string::npos) << r.output;
}
