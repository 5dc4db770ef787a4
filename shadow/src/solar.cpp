// Solar power models. Conventions and sources: solar.hpp and docs/solar.md.
#include "helio/shadow/solar.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/mapping/units.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

namespace helio::shadow {
namespace {

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

void require(bool ok, const std::string& field, double value, const char* range) {
  if (!ok) {
    throw RangeError("solar parameters: " + field + " = " + num(value) + " must be " + range);
  }
}

}  // namespace

Eigen::Vector3d panel_normal_enu(double heading_rad, double bank_rad, double pitch_rad) {
  // Body z (down) in NED is the third column of Rz(psi) Ry(theta) Rx(phi); the panel normal
  // is its negative, and (N, E, D) -> (E, N, U) swaps the first two and negates the third.
  const double sp = std::sin(heading_rad), cp = std::cos(heading_rad);
  const double sf = std::sin(bank_rad), cf = std::cos(bank_rad);
  const double st = std::sin(pitch_rad), ct = std::cos(pitch_rad);
  return {cp * sf - sp * st * cf, -sp * sf - cp * st * cf, ct * cf};
}

double incidence_cosine(const Pose& pose, const Eigen::Vector3d& sun_direction_enu) {
  return panel_normal_enu(pose).dot(sun_direction_enu);
}

double incidence_cosine_report(double bank_rad, double heading_from_east_ccw_rad,
                               double sun_azimuth_from_east_ccw_rad, double sun_elevation_rad) {
  return std::cos(bank_rad) * std::sin(sun_elevation_rad) -
         std::cos(sun_elevation_rad) *
             std::sin(sun_azimuth_from_east_ccw_rad - heading_from_east_ccw_rad) *
             std::sin(bank_rad);
}

double air_mass_kasten_young(double apparent_zenith_rad) {
  const double z_deg = rad_to_deg(apparent_zenith_rad);
  if (!std::isfinite(z_deg) || z_deg < 0 || z_deg >= 96.07995) {
    throw RangeError("air_mass_kasten_young: zenith " + num(z_deg) + " deg outside [0, 96.07995)");
  }
  return 1.0 / (std::cos(apparent_zenith_rad) + 0.50572 * std::pow(96.07995 - z_deg, -1.6364));
}

double clear_sky_irradiance_meinel(double apparent_zenith_rad) {
  if (!(apparent_zenith_rad < std::numbers::pi / 2)) return 0.0;  // also NaN -> 0
  const double am = air_mass_kasten_young(std::max(apparent_zenith_rad, 0.0));
  return 1353.0 * std::pow(0.7, std::pow(am, 0.678));
}

double cloud_attenuation(double altitude_m, double base_m, double top_m, double extinction_per_m) {
  if (altitude_m >= top_m) return 1.0;
  if (altitude_m >= base_m) return std::exp(-extinction_per_m * (top_m - altitude_m));
  return std::exp(-extinction_per_m * (top_m - base_m));
}

double altitude_transmittance(double altitude_m, double alpha, double beta, double scale_height_m) {
  const double tau = alpha - beta * std::exp(-altitude_m / scale_height_m);
  return std::clamp(tau, 0.0, alpha);
}

void SolarParams::validate() const {
  panel.validate("solar parameters");
  if (cloud) {
    require(std::isfinite(cloud->base_m), "cloud.base_m", cloud->base_m, "finite");
    require(std::isfinite(cloud->top_m) && cloud->top_m >= cloud->base_m, "cloud.top_m",
            cloud->top_m, ">= cloud.base_m");
    require(std::isfinite(cloud->extinction_per_m) && cloud->extinction_per_m >= 0,
            "cloud.extinction_per_m", cloud->extinction_per_m, ">= 0 1/m");
  }
  if (altitude_transmittance) {
    const auto& a = *altitude_transmittance;
    require(std::isfinite(a.alpha) && a.alpha > 0 && a.alpha <= 1, "altitude_transmittance.alpha",
            a.alpha, "in (0, 1] (a transmittance)");
    require(std::isfinite(a.beta) && a.beta >= 0 && a.beta <= a.alpha,
            "altitude_transmittance.beta", a.beta, "in [0, alpha]");
    require(std::isfinite(a.scale_height_m) && a.scale_height_m > 0,
            "altitude_transmittance.scale_height_m", a.scale_height_m, "> 0 m");
  }
}

namespace {

double get_number(const nlohmann::json& j, const std::string& where) {
  if (!j.is_number()) throw InputError("solar parameters: " + where + " must be a number");
  return j.get<double>();
}

void check_keys(const nlohmann::json& j, const std::string& where,
                std::initializer_list<const char*> allowed) {
  if (!j.is_object()) throw InputError("solar parameters: " + where + " must be an object");
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (std::none_of(allowed.begin(), allowed.end(),
                     [&](const char* k) { return it.key() == k; })) {
      throw InputError("solar parameters: unknown key '" + it.key() + "' in " + where);
    }
  }
}

}  // namespace

void to_json(nlohmann::json& j, const SolarParams& p) {
  j = nlohmann::json{
      {"efficiency", p.panel.efficiency},
      {"panel_area_m2", p.panel.area_m2},
      {"irradiance_model", p.irradiance_model == IrradianceModel::meinel ? "meinel" : "constant"},
      {"irradiance_w_m2", p.panel.irradiance_w_m2},
      {"cloud", nullptr},
      {"altitude_transmittance", nullptr}};
  if (p.cloud) {
    j["cloud"] = {{"base_m", p.cloud->base_m},
                  {"top_m", p.cloud->top_m},
                  {"extinction_per_m", p.cloud->extinction_per_m}};
  }
  if (p.altitude_transmittance) {
    j["altitude_transmittance"] = {{"alpha", p.altitude_transmittance->alpha},
                                   {"beta", p.altitude_transmittance->beta},
                                   {"scale_height_m", p.altitude_transmittance->scale_height_m}};
  }
}

void from_json(const nlohmann::json& j, SolarParams& p) {
  check_keys(j, "solar",
             {"efficiency", "panel_area_m2", "irradiance_model", "irradiance_w_m2", "cloud",
              "altitude_transmittance"});
  SolarParams out = p;
  if (j.contains("efficiency")) out.panel.efficiency = get_number(j["efficiency"], "efficiency");
  if (j.contains("panel_area_m2")) {
    out.panel.area_m2 = get_number(j["panel_area_m2"], "panel_area_m2");
  }
  if (j.contains("irradiance_w_m2")) {
    out.panel.irradiance_w_m2 = get_number(j["irradiance_w_m2"], "irradiance_w_m2");
  }
  if (j.contains("irradiance_model")) {
    const auto& m = j["irradiance_model"];
    if (m == "constant") {
      out.irradiance_model = IrradianceModel::constant;
    } else if (m == "meinel") {
      out.irradiance_model = IrradianceModel::meinel;
    } else {
      throw InputError(
          "solar parameters: irradiance_model must be \"constant\" or \"meinel\", got " + m.dump());
    }
  }
  if (j.contains("cloud")) {
    const auto& c = j["cloud"];
    if (c.is_null()) {
      out.cloud.reset();
    } else {
      check_keys(c, "cloud", {"base_m", "top_m", "extinction_per_m"});
      CloudLayer layer = out.cloud.value_or(CloudLayer{});
      if (c.contains("base_m")) layer.base_m = get_number(c["base_m"], "cloud.base_m");
      if (c.contains("top_m")) layer.top_m = get_number(c["top_m"], "cloud.top_m");
      if (c.contains("extinction_per_m")) {
        layer.extinction_per_m = get_number(c["extinction_per_m"], "cloud.extinction_per_m");
      }
      out.cloud = layer;
    }
  }
  if (j.contains("altitude_transmittance")) {
    const auto& a = j["altitude_transmittance"];
    if (a.is_null()) {
      out.altitude_transmittance.reset();
    } else {
      check_keys(a, "altitude_transmittance", {"alpha", "beta", "scale_height_m"});
      AltitudeTransmittance t = out.altitude_transmittance.value_or(AltitudeTransmittance{});
      if (a.contains("alpha")) t.alpha = get_number(a["alpha"], "altitude_transmittance.alpha");
      if (a.contains("beta")) t.beta = get_number(a["beta"], "altitude_transmittance.beta");
      if (a.contains("scale_height_m")) {
        t.scale_height_m = get_number(a["scale_height_m"], "altitude_transmittance.scale_height_m");
      }
      out.altitude_transmittance = t;
    }
  }
  out.validate();
  p = out;
}

double beam_irradiance(const SolarParams& params, const SunPosition& sun, double altitude_m) {
  if (!(sun.direction_enu.z() > 0)) return 0.0;
  double g = params.irradiance_model == IrradianceModel::meinel
                 ? clear_sky_irradiance_meinel(sun.apparent_zenith_rad)
                 : params.panel.irradiance_w_m2;
  if (params.cloud) {
    g *= cloud_attenuation(altitude_m, params.cloud->base_m, params.cloud->top_m,
                           params.cloud->extinction_per_m);
  }
  if (params.altitude_transmittance) {
    const auto& a = *params.altitude_transmittance;
    g *= altitude_transmittance(altitude_m, a.alpha, a.beta, a.scale_height_m);
  }
  return g;
}

double solar_power(const SolarParams& params, const Pose& pose, const SunPosition& sun, bool sunlit,
                   double altitude_m) {
  if (!sunlit) return 0.0;
  const double cos_theta = incidence_cosine(pose, sun.direction_enu);
  if (cos_theta <= 0) return 0.0;
  return params.panel.efficiency * params.panel.area_m2 * beam_irradiance(params, sun, altitude_m) *
         cos_theta;
}

double integrate_energy_j(const std::function<double(double)>& power_w, double t0_s, double t1_s,
                          int intervals) {
  if (!std::isfinite(t0_s) || !std::isfinite(t1_s)) {
    throw RangeError("integrate_energy_j: interval bounds must be finite");
  }
  if (intervals < 2) intervals = 2;
  if (intervals % 2 != 0) ++intervals;
  const double h = (t1_s - t0_s) / intervals;
  double sum = power_w(t0_s) + power_w(t1_s);
  for (int i = 1; i < intervals; ++i) sum += (i % 2 == 1 ? 4.0 : 2.0) * power_w(t0_s + i * h);
  return sum * h / 3.0;
}

}  // namespace helio::shadow
