// Solar power models: panel incidence, irradiance (constant or clear sky), a cloud layer and
// the altitude transmittance. Free functions plus one parameter struct (SolarParams) whose
// defaults are the report's (eta 0.2, S 0.3 m^2, G 380 W/m^2). Derivations, conventions and
// the report's faults that are corrected here: docs/solar.md.
#pragma once

#include "helio/shadow/environment.hpp"
#include "helio/shadow/panel.hpp"

#include <nlohmann/json_fwd.hpp>

#include <functional>
#include <optional>

namespace helio::shadow {

/// Unit normal of a panel lying flat on top of the vehicle, in local ENU, for heading psi
/// (from true north, eastward), bank phi (right wing down positive) and pitch theta (nose up
/// positive), radians, applied in the aerospace order yaw-pitch-roll:
/// n = (cos psi sin phi - sin psi sin theta cos phi,
///      -sin psi sin phi - cos psi sin theta cos phi,
///      cos theta cos phi).
Eigen::Vector3d panel_normal_enu(double heading_rad, double bank_rad, double pitch_rad);
inline Eigen::Vector3d panel_normal_enu(const Pose& pose) {
  return panel_normal_enu(pose.heading_rad, pose.bank_rad, pose.pitch_rad);
}

/// cos(theta) of the incidence angle: n . s for the panel normal of `pose` and a unit sun
/// direction in ENU. Negative when the sun is behind the panel.
double incidence_cosine(const Pose& pose, const Eigen::Vector3d& sun_direction_enu);

/// The report's formula (after Klesh & Kabamba 2009, JGCD 32(4)):
/// cos(theta) = cos(phi) sin(e) - cos(e) sin(a - psi) sin(phi), with bank phi right wing down,
/// sun elevation e, and the sun azimuth a and heading psi BOTH measured counterclockwise from
/// the east (x) axis. With Helio's angles (from north, eastward) the bank term changes sign;
/// incidence_cosine() equals this at pitch 0 once the angles are converted (test_solar.cpp).
double incidence_cosine_report(double bank_rad, double heading_from_east_ccw_rad,
                               double sun_azimuth_from_east_ccw_rad, double sun_elevation_rad);

/// Relative optical air mass, Kasten & Young (1989), Applied Optics 28(22) 4735:
/// AM = 1 / (cos z + 0.50572 (96.07995 - z_deg)^-1.6364), z the apparent zenith angle.
/// Valid up to z = 90 deg (AM about 38); throws RangeError beyond 96.07995 deg.
double air_mass_kasten_young(double apparent_zenith_rad);

/// Direct-beam clear-sky irradiance normal to the beam at sea level, W/m^2, after Meinel &
/// Meinel (1976) "Applied Solar Energy": G = 1353 * 0.7^(AM^0.678), AM from Kasten-Young.
/// 0 when the sun is at or below the horizon (apparent zenith >= 90 deg).
double clear_sky_irradiance_meinel(double apparent_zenith_rad);

/// Fraction of the beam left below/inside a cloud layer (report eq. "solar cost 2", after
/// Sun et al. 2019 / Kokhanovsky 2004): 1 above the top, exp(-beta (top - z)) inside,
/// exp(-beta (top - base)) below. Vertical path through the layer, as in the report.
double cloud_attenuation(double altitude_m, double base_m, double top_m, double extinction_per_m);

/// Atmospheric transmittance above altitude z: tau = alpha - beta exp(-z / delta), clamped to
/// [0, alpha]. alpha <= 1 is the transmittance at the top, so tau < 1 for all z. This is the
/// physically valid form of the report's eta S G exp(alpha - beta exp(-z/delta)) (docs/solar.md).
double altitude_transmittance(double altitude_m, double alpha, double beta, double scale_height_m);

enum class IrradianceModel {
  constant,  ///< G = SolarParams::panel.irradiance_w_m2 whenever the sun is above the horizon.
  meinel,    ///< clear_sky_irradiance_meinel().
};

/// A cloud layer between base and top altitude, metres, with extinction beta_c >= 0, 1/m.
struct CloudLayer {
  double base_m = 0;
  double top_m = 0;
  double extinction_per_m = 0;
};

/// Parameters of tau(z) = alpha - beta exp(-z / delta). Defaults: the values usually quoted with
/// this model (Sun et al. 2019, IEEE Trans. Commun.; see docs/solar.md for what was checked).
struct AltitudeTransmittance {
  double alpha = 0.8978;           ///< Transmittance at the top, (0, 1].
  double beta = 0.2804;            ///< Extinction at sea level, [0, alpha].
  double scale_height_m = 8000.0;  ///< delta, metres, > 0.
};

/// Solar power parameters, defaults from the report (Table of simulation parameters).
/// JSON keys: efficiency, panel_area_m2, irradiance_model ("constant" | "meinel"),
/// irradiance_w_m2, cloud {base_m, top_m, extinction_per_m} or null,
/// altitude_transmittance {alpha, beta, scale_height_m} or null. Missing keys keep defaults;
/// unknown keys throw InputError; bad values throw RangeError.
struct SolarParams {
  PanelParams panel;  ///< eta, S and the constant model's G (JSON: flat keys, see above).
  IrradianceModel irradiance_model = IrradianceModel::constant;
  std::optional<CloudLayer> cloud;                              ///< none by default
  std::optional<AltitudeTransmittance> altitude_transmittance;  ///< none by default

  /// Throws RangeError naming the field when a value is out of range.
  void validate() const;
};

void to_json(nlohmann::json& j, const SolarParams& p);
void from_json(const nlohmann::json& j, SolarParams& p);

/// Irradiance of the beam at altitude z (metres above sea level), normal to the beam, W/m^2:
/// the model's G times the cloud attenuation and the altitude transmittance if configured.
/// 0 when the sun is below the horizon (direction_enu.z() <= 0).
double beam_irradiance(const SolarParams& params, const SunPosition& sun, double altitude_m);

/// Electrical power of the panels, watts: P = eta S G cos(theta), 0 when cos(theta) < 0 or
/// when the vehicle is shaded (sunlit == false). altitude_m is above sea level.
double solar_power(const SolarParams& params, const Pose& pose, const SunPosition& sun, bool sunlit,
                   double altitude_m);

/// Energy of a power function over [t0_s, t1_s], joules: composite Simpson rule on `intervals`
/// (rounded up to even, >= 2) equal sub-intervals. Exact for cubic P(t); the caller chooses
/// intervals so that shadow edges are resolved (P jumps there).
double integrate_energy_j(const std::function<double(double)>& power_w, double t0_s, double t1_s,
                          int intervals);

}  // namespace helio::shadow
