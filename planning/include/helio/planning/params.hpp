// Vehicle and energy parameters of a solar-powered UAV, one struct with the report's defaults.
//
// Defaults are the report's Table "Parameters Used in the Simulation of Section 4"
// (report.tex, Energy-Aware 3D Navigation) plus the energy floor E_min = 50 J stated in its
// text. Climb and descent rates are not given by the report; they default to the cruise speed.
#pragma once

#include <nlohmann/json_fwd.hpp>
#include "helio/shadow/panel.hpp"

#include <string>

namespace helio::planning {

/// Where the harvested solar power comes from.
enum class SolarSource {
  Constant,     ///< eta * S * P_sd whenever Environment::sunlit is true (the report's table).
  Environment,  ///< Environment::solar_power(pose, t) (panel incidence, irradiance model).
};

/// Vehicle, battery and solar-panel parameters. All SI units. Validated by validate().
struct VehicleParams {
  double speed_mps = 12.0;         ///< Horizontal cruise speed v, m/s, > 0.
  double climb_rate_mps = 12.0;    ///< Vertical speed when climbing, m/s, > 0 (not in report).
  double descent_rate_mps = 12.0;  ///< Vertical speed when descending, m/s, > 0 (not in report).
  double z_min_m = 40.0;           ///< Lowest allowed altitude z^min, m.
  double z_max_m = 200.0;          ///< Highest allowed altitude z^max, m, >= z_min_m.
  double power_cruise_w = 30.0;    ///< P(v): electrical power in level flight at v, W, >= 0.
  double power_climb_w = 34.0;     ///< P_up: power while climbing, W, >= 0.
  double power_descent_w = 26.0;   ///< P_down: power while descending, W, >= 0.
  /// eta, S and P_sd (JSON keys panel_efficiency, panel_area_m2, solar_density_w_m2).
  shadow::PanelParams panel;
  double battery_capacity_j = 670;  ///< E_Batt, battery capacity, J, > 0.
  double battery_min_j = 50;        ///< E_min, energy floor never to be crossed, J, [0, capacity].
  double battery_initial_j = -1;    ///< Battery at departure, J; < 0 means "full" (= capacity).
  SolarSource solar_source = SolarSource::Constant;  ///< See SolarSource.

  /// Throws helio::RangeError naming the field when a value is NaN, infinite or out of range:
  /// "<where>.<field>: must be ..." (`where` e.g. "scenario.json: vehicle").
  void validate(const std::string& where = "vehicle parameters") const;

  /// Battery at departure, J (capacity when battery_initial_j < 0).
  double initial_battery_j() const {
    return battery_initial_j < 0 ? battery_capacity_j : battery_initial_j;
  }
  /// eta * S * P_sd, W: harvested power in direct sun with SolarSource::Constant.
  double constant_solar_power_w() const { return panel.peak_power_w(); }
};

/// Reads parameters from a JSON object whose keys are the field names above (all optional,
/// unknown keys rejected; "solar_source" is "constant" or "environment"). Missing keys keep
/// their defaults; the result is validated. `source` and `path` name the object in messages
/// ("scenario.json: vehicle.speed_mps: must be ..."): InputError for unknown keys and wrong
/// types, RangeError for bad values.
VehicleParams vehicle_params_from_json(const nlohmann::json& j,
                                       const std::string& source = "vehicle parameters",
                                       const std::string& path = "");

/// Reads a JSON file holding vehicle parameters (see vehicle_params_from_json).
VehicleParams load_vehicle_params(const std::string& path);

/// nlohmann ADL: all fields as a JSON object / strict read (vehicle_params_from_json).
void to_json(nlohmann::json& j, const VehicleParams& p);
void from_json(const nlohmann::json& j, VehicleParams& p);

}  // namespace helio::planning
