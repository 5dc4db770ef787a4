// Sun position from ERFA (the C port of IAU SOFA). See sun.hpp for the chain.
#include "helio/shadow/sun.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/mapping/units.hpp"

#include <erfa.h>
#include <erfam.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>

namespace helio::shadow {
namespace {

constexpr double kWavelengthUm = 0.55;  // visual; the refraction constants depend on it

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

void check_site(double lat_deg, double lon_deg, double height_m) {
  if (!std::isfinite(lat_deg) || lat_deg < -90.0 || lat_deg > 90.0) {
    throw RangeError("sun_position: latitude " + num(lat_deg) + " deg outside [-90, 90]");
  }
  if (!std::isfinite(lon_deg) || lon_deg < -180.0 || lon_deg >= 360.0) {
    throw RangeError("sun_position: longitude " + num(lon_deg) + " deg outside [-180, 360)");
  }
  if (!std::isfinite(height_m) || height_m < -500.0 || height_m > 100000.0) {
    throw RangeError("sun_position: height " + num(height_m) + " m outside [-500, 100000]");
  }
}

void check_atmosphere(const Atmosphere& a) {
  if (!std::isfinite(a.pressure_hpa) || a.pressure_hpa < 0 || a.pressure_hpa > 2000) {
    throw RangeError("sun_position: pressure " + num(a.pressure_hpa) + " hPa outside [0, 2000]");
  }
  if (!std::isfinite(a.temperature_c) || a.temperature_c < -150 || a.temperature_c > 200) {
    throw RangeError("sun_position: temperature " + num(a.temperature_c) +
                     " C outside [-150, 200]");
  }
  if (!std::isfinite(a.relative_humidity) || a.relative_humidity < 0 || a.relative_humidity > 1) {
    throw RangeError("sun_position: relative humidity " + num(a.relative_humidity) +
                     " outside [0, 1]");
  }
}

/// Geometric and apparent (refracted) zenith distance and the azimuth, radians.
struct Observed {
  double azimuth, zenith, apparent_zenith;
};

Observed observe(double lat_deg, double lon_deg, double height_m, UtcTime t,
                 const Atmosphere& atm) {
  if (!std::isfinite(t.unix_s)) throw RangeError("sun_position: time is not finite");
  // Years 0001 to 9999 (also keeps the day count below inside a long; found by the fuzzer).
  if (t.unix_s < -62135596800.0 || t.unix_s > 253402300799.0)
    throw RangeError("sun_position: time " + std::to_string(t.unix_s) +
                     " s since 1970 is outside the years 0001 to 9999");
  // UTC calendar fields from POSIX seconds (leap seconds are not counted in POSIX time, so
  // the day number and the second of the day are exact; ERFA handles the UTC day length).
  using namespace std::chrono;
  const double day_f = std::floor(t.unix_s / 86400.0);
  double sec_of_day = t.unix_s - day_f * 86400.0;
  if (sec_of_day >= 86400.0) sec_of_day = std::nextafter(86400.0, 0.0);
  const year_month_day ymd{sys_days{days{static_cast<long>(day_f)}}};
  const int hh = static_cast<int>(sec_of_day / 3600.0);
  const int mm = static_cast<int>((sec_of_day - hh * 3600.0) / 60.0);
  const double ss = sec_of_day - hh * 3600.0 - mm * 60.0;

  double utc1 = 0, utc2 = 0, tai1 = 0, tai2 = 0, tt1 = 0, tt2 = 0;
  if (eraDtf2d("UTC", int(ymd.year()), int(unsigned(ymd.month())), int(unsigned(ymd.day())), hh, mm,
               ss, &utc1, &utc2) < 0 ||
      eraUtctai(utc1, utc2, &tai1, &tai2) < 0 || eraTaitt(tai1, tai2, &tt1, &tt2) != 0) {
    throw RangeError("sun_position: ERFA cannot convert the time " + format_iso8601(t) +
                     " to TT (year outside the leap-second table)");
  }

  // UT1 = UTC + dut1 with dut1 = 0 (UT1 taken as UTC: the error, |UT1-UTC| < 0.9 s, moves the
  // sun by < 0.004 deg in hour angle).
  double ut11 = 0, ut12 = 0;
  if (eraUtcut1(utc1, utc2, 0.0, &ut11, &ut12) < 0) {
    throw RangeError("sun_position: ERFA rejects the date " + format_iso8601(t));
  }

  // Earth heliocentric (pvh) and barycentric (pvb) state, au and au/day, BCRS.
  double pvh[2][3], pvb[2][3];
  eraEpv00(tt1, tt2, pvh, pvb);

  // Star-independent astrometry for this observer: the steps of eraApco13, done here so that
  // the ephemeris above (a third of the cost) is evaluated once and its velocities are at
  // hand for the light time. IAU 2006/2000A precession-nutation, polar motion 0.
  double rnpb[3][3];
  eraPnm06a(tt1, tt2, rnpb);
  double x = 0, y = 0;
  eraBpn2xy(rnpb, &x, &y);
  const double s_cio = eraS06(tt1, tt2, x, y);
  const double theta = eraEra00(ut11, ut12);
  const double sp = eraSp00(tt1, tt2);
  double refa = 0, refb = 0;
  eraRefco(atm.pressure_hpa, atm.temperature_c, atm.relative_humidity, kWavelengthUm, &refa, &refb);
  eraASTROM astrom;
  eraApco(tt1, tt2, pvb, pvh[0], x, y, s_cio, theta, deg_to_rad(lon_deg), deg_to_rad(lat_deg),
          height_m, 0.0, 0.0, sp, refa, refb, &astrom);

  // Observer -> Sun (au, BCRS axes): the Sun at the emission time t - tau seen from the
  // observer at t. astrom.eh is the unit vector Sun -> observer, astrom.em its length.
  double p[3];
  const double tau_days = astrom.em * ERFA_AULT / ERFA_DAYSEC;
  for (int i = 0; i < 3; ++i) {
    const double sun_velocity = pvb[1][i] - pvh[1][i];  // Sun's barycentric velocity
    p[i] = -astrom.eh[i] * astrom.em - sun_velocity * tau_days;
  }
  double ra = 0, dec = 0;
  eraC2s(p, &ra, &dec);
  ra = eraAnp(ra);

  // Astrometric place -> CIRS. Parallax and proper motion are zero: the place is already
  // topocentric. eraAtciq then applies light deflection (negligible for the Sun itself),
  // aberration with the observer's barycentric velocity and bias-precession-nutation.
  double ri = 0, di = 0;
  eraAtciq(ra, dec, 0.0, 0.0, 0.0, 0.0, &astrom, &ri, &di);

  double aob = 0, zob = 0, hob = 0, dob = 0, rob = 0;
  eraAtioq(ri, di, &astrom, &aob, &zob, &hob, &dob, &rob);
  Observed out{};
  out.apparent_zenith = zob;
  // Geometric: the same context with the refraction constants zeroed (as pressure 0 would).
  astrom.refa = 0;
  astrom.refb = 0;
  eraAtioq(ri, di, &astrom, &aob, &zob, &hob, &dob, &rob);
  out.azimuth = eraAnp(aob);
  out.zenith = zob;
  if (atm.pressure_hpa == 0) out.apparent_zenith = out.zenith;
  return out;
}

SunPosition make_position(const Observed& o, bool refraction) {
  SunPosition s;
  s.azimuth_rad = o.azimuth;
  s.zenith_rad = o.zenith;
  s.apparent_zenith_rad = o.apparent_zenith;
  s.direction_enu = sun_direction_enu(o.azimuth, refraction ? o.apparent_zenith : o.zenith);
  return s;
}

}  // namespace

Atmosphere standard_atmosphere(double height_m, double temperature_c) {
  Atmosphere a;
  a.pressure_hpa = 1013.25 * std::exp(-height_m / (29.3 * 288.0));
  a.temperature_c = temperature_c;
  return a;
}

SunPosition sun_position(double lat_deg, double lon_deg, double height_m, UtcTime t,
                         const Atmosphere& atmosphere) {
  check_site(lat_deg, lon_deg, height_m);
  check_atmosphere(atmosphere);
  return make_position(observe(lat_deg, lon_deg, height_m, t, atmosphere), atmosphere.refraction);
}

Eigen::Vector3d sun_direction_enu(double azimuth_rad, double zenith_rad) {
  const double sz = std::sin(zenith_rad);
  return {std::sin(azimuth_rad) * sz, std::cos(azimuth_rad) * sz, std::cos(zenith_rad)};
}

// ---------------------------------------------------------------------------------------------

SunCache::SunCache(double lat_deg, double lon_deg, double height_m, UtcTime start, double step_s,
                   std::size_t count, const Atmosphere& atmosphere)
    : start_(start), step_s_(step_s), refraction_(atmosphere.refraction) {
  check_site(lat_deg, lon_deg, height_m);
  check_atmosphere(atmosphere);
  if (!std::isfinite(step_s) || step_s <= 0) {
    throw RangeError("SunCache: step " + num(step_s) + " s must be positive");
  }
  if (count < 2) throw RangeError("SunCache: needs at least 2 slots, got " + std::to_string(count));
  slots_.reserve(count);
  geometric_.reserve(count);
  apparent_.reserve(count);
  for (std::size_t k = 0; k < count; ++k) {
    const Observed o = observe(lat_deg, lon_deg, height_m, time(k), atmosphere);
    slots_.push_back(make_position(o, refraction_));
    geometric_.push_back(sun_direction_enu(o.azimuth, o.zenith));
    apparent_.push_back(sun_direction_enu(o.azimuth, o.apparent_zenith));
  }
}

SunPosition SunCache::at(UtcTime t) const {
  if (!contains(t)) {
    throw RangeError("SunCache: time " + format_iso8601(t) + " outside the cached interval " +
                     format_iso8601(start_) + " .. " + format_iso8601(end()));
  }
  return at_unchecked(t);
}

SunPosition SunCache::at_unchecked(UtcTime t) const {
  const std::size_t n = slots_.size();
  double u = (t.unix_s - start_.unix_s) / step_s_;
  if (!(u >= 0.0)) u = 0.0;  // also NaN
  u = std::min(u, double(n - 1));
  std::size_t k = std::min(static_cast<std::size_t>(u), n - 2);
  const double f = u - double(k);
  if (f == 0.0) return slots_[k];

  // Catmull-Rom: tangents from central differences, one-sided at the ends.
  auto interpolate = [&](const std::vector<Eigen::Vector3d>& v) {
    const Eigen::Vector3d& p0 = v[k];
    const Eigen::Vector3d& p1 = v[k + 1];
    const Eigen::Vector3d m0 =
        k > 0 ? Eigen::Vector3d(0.5 * (p1 - v[k - 1])) : Eigen::Vector3d(p1 - p0);
    const Eigen::Vector3d m1 =
        k + 2 < n ? Eigen::Vector3d(0.5 * (v[k + 2] - p0)) : Eigen::Vector3d(p1 - p0);
    const double f2 = f * f, f3 = f2 * f;
    const Eigen::Vector3d r = (2 * f3 - 3 * f2 + 1) * p0 + (f3 - 2 * f2 + f) * m0 +
                              (-2 * f3 + 3 * f2) * p1 + (f3 - f2) * m1;
    return Eigen::Vector3d(r.normalized());
  };
  const Eigen::Vector3d g = interpolate(geometric_);
  const Eigen::Vector3d a = interpolate(apparent_);
  SunPosition s;
  s.azimuth_rad = eraAnp(std::atan2(g.x(), g.y()));
  s.zenith_rad = std::acos(std::clamp(g.z(), -1.0, 1.0));
  s.apparent_zenith_rad = std::acos(std::clamp(a.z(), -1.0, 1.0));
  s.direction_enu = refraction_ ? a : g;
  return s;
}

}  // namespace helio::shadow
