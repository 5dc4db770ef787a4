#include "helio/planning/params.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/mapping/json_reader.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>
#include <sstream>

namespace helio::planning {
namespace {

// Plausibility limits: a speed of 1000 m/s or an altitude of 100 km is a unit mistake.
constexpr double kMaxRateMps = 1000;
constexpr double kMaxAltitudeM = 1e5;

void check(bool ok, const std::string& where, const char* field, double value, const char* rule) {
  if (!ok || !std::isfinite(value)) {
    std::ostringstream msg;
    // "file: vehicle" + ".field", or "file:" + " field" at a document's root.
    msg << where
        << (where.empty()         ? ""
            : where.back() == ':' ? " "
                                  : ".")
        << field << ": must be " << rule << " (got " << value << ")";
    throw RangeError(msg.str());
  }
}

/// The panel's fields as the vehicle JSON spells them.
constexpr shadow::PanelKeys kPanelKeys{"panel_efficiency", "panel_area_m2", "solar_density_w_m2"};

struct NumberField {
  const char* name;
  double VehicleParams::*member;
};

constexpr NumberField kNumberFields[] = {
    {"speed_mps", &VehicleParams::speed_mps},
    {"climb_rate_mps", &VehicleParams::climb_rate_mps},
    {"descent_rate_mps", &VehicleParams::descent_rate_mps},
    {"z_min_m", &VehicleParams::z_min_m},
    {"z_max_m", &VehicleParams::z_max_m},
    {"power_cruise_w", &VehicleParams::power_cruise_w},
    {"power_climb_w", &VehicleParams::power_climb_w},
    {"power_descent_w", &VehicleParams::power_descent_w},
    {"battery_capacity_j", &VehicleParams::battery_capacity_j},
    {"battery_min_j", &VehicleParams::battery_min_j},
    {"battery_initial_j", &VehicleParams::battery_initial_j},
};

}  // namespace

void VehicleParams::validate(const std::string& where) const {
  check(speed_mps > 0 && speed_mps < kMaxRateMps, where, "speed_mps", speed_mps,
        "in (0, 1000) m/s");
  check(climb_rate_mps > 0 && climb_rate_mps < kMaxRateMps, where, "climb_rate_mps", climb_rate_mps,
        "in (0, 1000) m/s");
  check(descent_rate_mps > 0 && descent_rate_mps < kMaxRateMps, where, "descent_rate_mps",
        descent_rate_mps, "in (0, 1000) m/s");
  check(std::abs(z_min_m) < kMaxAltitudeM, where, "z_min_m", z_min_m, "in (-1e5, 1e5) m");
  check(z_max_m >= z_min_m && z_max_m < kMaxAltitudeM, where, "z_max_m", z_max_m,
        "in [z_min_m, 1e5) m");
  check(power_cruise_w >= 0, where, "power_cruise_w", power_cruise_w, ">= 0 W");
  check(power_climb_w >= 0, where, "power_climb_w", power_climb_w, ">= 0 W");
  check(power_descent_w >= 0, where, "power_descent_w", power_descent_w, ">= 0 W");
  panel.validate(where, kPanelKeys);
  check(battery_capacity_j > 0, where, "battery_capacity_j", battery_capacity_j, "> 0 J");
  check(battery_min_j >= 0 && battery_min_j <= battery_capacity_j, where, "battery_min_j",
        battery_min_j, "in [0, battery_capacity_j] J");
  check(battery_initial_j <= battery_capacity_j, where, "battery_initial_j", battery_initial_j,
        "<= battery_capacity_j J (negative = full)");
  if (battery_initial_j >= 0)
    check(battery_initial_j >= battery_min_j, where, "battery_initial_j", battery_initial_j,
          ">= battery_min_j J");
}

VehicleParams vehicle_params_from_json(const nlohmann::json& j, const std::string& source,
                                       const std::string& path) {
  std::vector<std::string_view> keys{"solar_source"};
  for (const auto& f : kNumberFields) keys.push_back(f.name);
  for (const char* k : {kPanelKeys.efficiency, kPanelKeys.area, kPanelKeys.irradiance})
    keys.push_back(k);
  const JsonReader r(j, source, path, std::move(keys));
  VehicleParams p;
  for (const auto& f : kNumberFields) r.read(f.name, p.*(f.member));
  r.read(kPanelKeys.efficiency, p.panel.efficiency);
  r.read(kPanelKeys.area, p.panel.area_m2);
  r.read(kPanelKeys.irradiance, p.panel.irradiance_w_m2);
  r.read_choice("solar_source", p.solar_source,
                {{"constant", SolarSource::Constant}, {"environment", SolarSource::Environment}});
  p.validate(path.empty() ? source + ":" : source + ": " + path);
  return p;
}

VehicleParams load_vehicle_params(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot open file");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    throw InputError(path + ": malformed JSON: " + e.what());
  }
  return vehicle_params_from_json(j, path);
}

void to_json(nlohmann::json& j, const VehicleParams& p) {
  j = nlohmann::json::object();
  for (const auto& f : kNumberFields) j[f.name] = p.*(f.member);
  j[kPanelKeys.efficiency] = p.panel.efficiency;
  j[kPanelKeys.area] = p.panel.area_m2;
  j[kPanelKeys.irradiance] = p.panel.irradiance_w_m2;
  j["solar_source"] = p.solar_source == SolarSource::Constant ? "constant" : "environment";
}

void from_json(const nlohmann::json& j, VehicleParams& p) { p = vehicle_params_from_json(j); }

}  // namespace helio::planning
