// Solar power models: air mass against published values (pvlib's test table for Kasten &
// Young 1989), the rest against hand computations written out in the comments.
#include "helio/mapping/errors.hpp"
#include "helio/mapping/units.hpp"
#include "helio/shadow/solar.hpp"
#include "helio/shadow/sun.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <numbers>

using namespace helio::shadow;
using helio::deg_to_rad;
using std::numbers::pi;

namespace {

Eigen::Vector3d sun_dir(double az_deg, double elev_deg) {
  return sun_direction_enu(deg_to_rad(az_deg), deg_to_rad(90.0 - elev_deg));
}

Pose pose(double heading_deg, double bank_deg, double pitch_deg = 0) {
  Pose p;
  p.heading_rad = deg_to_rad(heading_deg);
  p.bank_rad = deg_to_rad(bank_deg);
  p.pitch_rad = deg_to_rad(pitch_deg);
  return p;
}

SunPosition sun_at(double az_deg, double elev_deg) {
  SunPosition s;
  s.azimuth_rad = deg_to_rad(az_deg);
  s.zenith_rad = s.apparent_zenith_rad = deg_to_rad(90.0 - elev_deg);
  s.direction_enu = sun_dir(az_deg, elev_deg);
  return s;
}

}  // namespace

TEST(Solar, PanelNormal) {
  // Level: straight up.
  EXPECT_TRUE(panel_normal_enu(0.3, 0, 0).isApprox(Eigen::Vector3d(0, 0, 1)));
  // Heading north, 90 deg right wing down: the top of the wing faces east (+x).
  EXPECT_TRUE(panel_normal_enu(0, pi / 2, 0).isApprox(Eigen::Vector3d(1, 0, 0), 1e-12));
  // Heading east, 90 deg right wing down: the right wing points south, the top faces south.
  EXPECT_TRUE(panel_normal_enu(pi / 2, pi / 2, 0).isApprox(Eigen::Vector3d(0, -1, 0), 1e-12));
  // Heading north, nose up 30 deg: the top tilts backwards (south): (0, -sin30, cos30).
  EXPECT_TRUE(
      panel_normal_enu(0, 0, pi / 6).isApprox(Eigen::Vector3d(0, -0.5, std::sqrt(3.0) / 2), 1e-12));
  EXPECT_NEAR(panel_normal_enu(1.1, 0.4, -0.3).norm(), 1.0, 1e-12);
}

TEST(Solar, BankZeroGivesSinElevation) {
  // n = (0,0,1) so n.s = s_z = sin(e): e = 30 deg -> 0.5, whatever heading and azimuth.
  for (double heading : {0.0, 45.0, 200.0}) {
    for (double az : {0.0, 135.0, 300.0}) {
      EXPECT_NEAR(incidence_cosine(pose(heading, 0), sun_dir(az, 30)), 0.5, 1e-12);
    }
  }
}

TEST(Solar, NinetyDegreeBank) {
  // Heading north, bank 90: normal east. Sun low in the west (az 270, e 0): n.s = -1, the
  // sun is behind the panel -> no power. Sun in the zenith: n.s = 0 -> no power either.
  EXPECT_NEAR(incidence_cosine(pose(0, 90), sun_dir(270, 0)), -1.0, 1e-12);
  EXPECT_NEAR(incidence_cosine(pose(0, 90), sun_dir(0, 90)), 0.0, 1e-12);
  const SolarParams params;
  EXPECT_EQ(solar_power(params, pose(0, 90), sun_at(270, 0.5), true, 0), 0.0);
  // Sun low in the east (az 90, e 0): the panel faces it, cos = 1.
  EXPECT_NEAR(incidence_cosine(pose(0, 90), sun_dir(90, 0)), 1.0, 1e-12);
}

TEST(Solar, PitchFacesTheSun) {
  // Heading north, nose up 30 deg: n = (0, -1/2, sqrt3/2). Sun due south at 60 deg elevation:
  // s = (0, -cos60, sin60) = (0, -1/2, sqrt3/2) -> n.s = 1/4 + 3/4 = 1.
  EXPECT_NEAR(incidence_cosine(pose(0, 0, 30), sun_dir(180, 60)), 1.0, 1e-12);
  // Same pitch, sun due north at 60: n.s = -1/4 + 3/4 = 1/2.
  EXPECT_NEAR(incidence_cosine(pose(0, 0, 30), sun_dir(0, 60)), 0.5, 1e-12);
}

// The report's formula (Klesh & Kabamba) equals n.s at pitch 0 when heading and sun azimuth are
// measured counterclockwise from east: psi' = 90 - psi, a' = 90 - a.
TEST(Solar, ReportFormulaMatchesVectorFormAtPitchZero) {
  for (double heading : {0.0, 30.0, 100.0, 250.0}) {
    for (double bank : {-40.0, -10.0, 0.0, 15.0, 60.0}) {
      for (double az : {10.0, 90.0, 200.0, 330.0}) {
        for (double el : {-5.0, 5.0, 35.0, 80.0}) {
          const double vec = incidence_cosine(pose(heading, bank), sun_dir(az, el));
          const double rep = incidence_cosine_report(deg_to_rad(bank), deg_to_rad(90 - heading),
                                                     deg_to_rad(90 - az), deg_to_rad(el));
          EXPECT_NEAR(vec, rep, 1e-12) << heading << " " << bank << " " << az << " " << el;
        }
      }
    }
  }
  // With Helio's angles plugged in directly the bank term flips sign. Heading north, bank 30,
  // sun east on the horizon: n = (sin30, 0, cos30), s = (1, 0, 0) -> n.s = +0.5, while the
  // formula with psi = 0, a = 90 gives cos30*0 - 1*sin(90)*sin30 = -0.5.
  EXPECT_NEAR(incidence_cosine(pose(0, 30), sun_dir(90, 0)), 0.5, 1e-12);
  EXPECT_NEAR(incidence_cosine_report(deg_to_rad(30), 0, deg_to_rad(90), 0), -0.5, 1e-12);
}

TEST(Solar, PowerWithReportDefaults) {
  // eta S G = 0.2 * 0.3 m^2 * 380 W/m^2 = 22.8 W with the sun square on the panel.
  const SolarParams params;
  EXPECT_NEAR(solar_power(params, pose(0, 0), sun_at(0, 90), true, 100), 22.8, 1e-9);
  // e = 30 deg, level: 22.8 * 0.5 = 11.4 W.
  EXPECT_NEAR(solar_power(params, pose(77, 0), sun_at(123, 30), true, 100), 11.4, 1e-9);
  // Shaded, or sun below the horizon: nothing.
  EXPECT_EQ(solar_power(params, pose(0, 0), sun_at(0, 90), false, 100), 0.0);
  EXPECT_EQ(solar_power(params, pose(0, 0), sun_at(0, -3), true, 100), 0.0);
  // Tilted towards a sun below the horizon still gets nothing (no light).
  EXPECT_EQ(solar_power(params, pose(0, 90), sun_at(90, -1), true, 100), 0.0);
}

// Published relative air mass of Kasten & Young (1989) at apparent zeniths 0, 80 and 89.9 deg:
// 1.000, 5.586, 36.467, quoted to 0.001 in pvlib-python's pvlib/tests/test_atmosphere.py
// (test_airmass, model 'kastenyoung1989'), computed there by an independent implementation.
TEST(Solar, KastenYoungAirMassAgreesWithPublishedValues) {
  EXPECT_NEAR(air_mass_kasten_young(0), 1.000, 0.001);
  EXPECT_NEAR(air_mass_kasten_young(deg_to_rad(80)), 5.586, 0.001);
  EXPECT_NEAR(air_mass_kasten_young(deg_to_rad(89.9)), 36.467, 0.001);
  // Beyond the fit's pole at 96.07995 deg the model is undefined.
  EXPECT_THROW(air_mass_kasten_young(deg_to_rad(97)), helio::RangeError);
  EXPECT_THROW(air_mass_kasten_young(-0.1), helio::RangeError);
}

// Meinel & Meinel (1976): G = 1353 * 0.7^(AM^0.678) W/m^2. At AM 1 (sun at the zenith by
// definition of AM; Kasten-Young gives 0.99971) the model is 0.7 of the 1353 W/m^2 solar
// constant it assumes, 947.1 W/m^2; with the published air masses above: 80 deg -> AM 5.586,
// 5.586^0.678 = 3.2102, 0.7^3.2102 = 0.31822 -> 430.6 W/m^2; 89.9 deg -> AM 36.467,
// 36.467^0.678 = 11.454, 0.7^11.454 = 0.016815 -> 22.75 W/m^2. (No table of the model's own
// values was available to us; the published input is the air mass.)
TEST(Solar, MeinelClearSkyWithPublishedAirMasses) {
  EXPECT_NEAR(clear_sky_irradiance_meinel(0), 0.7 * 1353, 0.2);
  EXPECT_NEAR(clear_sky_irradiance_meinel(deg_to_rad(80)), 430.6, 0.2);
  EXPECT_NEAR(clear_sky_irradiance_meinel(deg_to_rad(89.9)), 22.75, 0.05);
  EXPECT_EQ(clear_sky_irradiance_meinel(deg_to_rad(90)), 0.0);
  EXPECT_EQ(clear_sky_irradiance_meinel(deg_to_rad(120)), 0.0);
  // Monotone: lower sun, less light.
  EXPECT_GT(clear_sky_irradiance_meinel(deg_to_rad(80)),
            clear_sky_irradiance_meinel(deg_to_rad(85)));
}

TEST(Solar, CloudLayer) {
  // Layer 1000..2000 m, beta_c = 0.001 1/m.
  //  above (2500): 1; at the top (2000): exp(0) = 1
  //  inside (1500): exp(-0.001 * 500) = exp(-0.5) = 0.606531
  //  at the base (1000) and below (500): exp(-0.001 * 1000) = exp(-1) = 0.367879
  EXPECT_DOUBLE_EQ(cloud_attenuation(2500, 1000, 2000, 0.001), 1.0);
  EXPECT_DOUBLE_EQ(cloud_attenuation(2000, 1000, 2000, 0.001), 1.0);
  EXPECT_NEAR(cloud_attenuation(1500, 1000, 2000, 0.001), 0.606531, 1e-6);
  EXPECT_NEAR(cloud_attenuation(1000, 1000, 2000, 0.001), 0.367879, 1e-6);
  EXPECT_NEAR(cloud_attenuation(500, 1000, 2000, 0.001), 0.367879, 1e-6);
  // beta_c = 0: clouds are transparent.
  EXPECT_DOUBLE_EQ(cloud_attenuation(500, 1000, 2000, 0.0), 1.0);
}

TEST(Solar, AltitudeTransmittanceStaysBelowOne) {
  // tau(0) = 0.8978 - 0.2804 = 0.6174; tau(8000) = 0.8978 - 0.2804/e = 0.794647.
  EXPECT_NEAR(altitude_transmittance(0, 0.8978, 0.2804, 8000), 0.6174, 1e-12);
  EXPECT_NEAR(altitude_transmittance(8000, 0.8978, 0.2804, 8000), 0.794647, 1e-6);
  double previous = 0;
  for (double z = -500; z <= 100000; z += 250) {
    const double tau = altitude_transmittance(z, 0.8978, 0.2804, 8000);
    EXPECT_LT(tau, 1.0) << z;
    EXPECT_LE(tau, 0.8978) << z;
    EXPECT_GE(tau, previous) << z;  // more air above, less light
    previous = tau;
  }
  // The report's exp(alpha - beta exp(-z/delta)) at z = 0 is exp(0.6174) = 1.854 > 1: a
  // "transmittance" that amplifies sunlight. That form is deliberately left out (docs/solar.md).
  EXPECT_GT(std::exp(0.8978 - 0.2804), 1.0);
}

TEST(Solar, BeamIrradianceCombinesTheFactors) {
  SolarParams p;
  p.cloud = CloudLayer{1000, 2000, 0.001};
  p.altitude_transmittance = AltitudeTransmittance{};
  // At 1500 m: 380 * exp(-0.5) * (0.8978 - 0.2804 exp(-1500/8000)).
  //  exp(-0.1875) = 0.829029 -> tau = 0.8978 - 0.232460 = 0.665340
  //  380 * 0.606531 * 0.665340 = 153.35 W/m^2
  EXPECT_NEAR(beam_irradiance(p, sun_at(0, 45), 1500), 153.35, 0.01);
  EXPECT_EQ(beam_irradiance(p, sun_at(0, -1), 1500), 0.0);
}

TEST(Solar, ParamsJson) {
  const SolarParams defaults;
  nlohmann::json j = defaults;
  EXPECT_DOUBLE_EQ(j.at("efficiency").get<double>(), 0.2);
  EXPECT_DOUBLE_EQ(j.at("panel_area_m2").get<double>(), 0.3);
  EXPECT_DOUBLE_EQ(j.at("irradiance_w_m2").get<double>(), 380.0);
  EXPECT_TRUE(j.at("cloud").is_null());

  auto parsed = nlohmann::json::parse(R"({"efficiency": 0.25, "irradiance_model": "meinel",
      "cloud": {"base_m": 800, "top_m": 1200, "extinction_per_m": 0.002},
      "altitude_transmittance": {"alpha": 0.9}})")
                    .get<SolarParams>();
  EXPECT_DOUBLE_EQ(parsed.panel.efficiency, 0.25);
  EXPECT_DOUBLE_EQ(parsed.panel.area_m2, 0.3);  // missing keys keep defaults
  EXPECT_EQ(parsed.irradiance_model, IrradianceModel::meinel);
  ASSERT_TRUE(parsed.cloud.has_value());
  EXPECT_DOUBLE_EQ(parsed.cloud->top_m, 1200);
  ASSERT_TRUE(parsed.altitude_transmittance.has_value());
  EXPECT_DOUBLE_EQ(parsed.altitude_transmittance->alpha, 0.9);
  EXPECT_DOUBLE_EQ(parsed.altitude_transmittance->beta, 0.2804);

  // Round trip.
  const nlohmann::json again = parsed;
  const auto back = again.get<SolarParams>();
  EXPECT_DOUBLE_EQ(back.cloud->extinction_per_m, 0.002);
  EXPECT_EQ(back.irradiance_model, IrradianceModel::meinel);

  auto parse = [](const char* text) { return nlohmann::json::parse(text).get<SolarParams>(); };
  EXPECT_THROW(parse(R"({"efficency": 0.2})"), helio::InputError);  // misspelt key
  EXPECT_THROW(parse(R"({"cloud": {"base": 1}})"), helio::InputError);
  EXPECT_THROW(parse(R"({"efficiency": "high"})"), helio::InputError);
  // A value outside its set of names is a range error, as everywhere in the strict reader.
  EXPECT_THROW(parse(R"({"irradiance_model": "ashrae"})"), helio::RangeError);
  EXPECT_THROW(parse(R"({"panel_area_m2": -1})"), helio::RangeError);
  EXPECT_THROW(parse(R"({"efficiency": 1.5})"), helio::RangeError);
  EXPECT_THROW(parse(R"({"cloud": {"base_m": 2000, "top_m": 1000}})"), helio::RangeError);
  EXPECT_THROW(parse(R"({"cloud": {"top_m": 10, "extinction_per_m": -0.1}})"), helio::RangeError);
  EXPECT_THROW(parse(R"({"altitude_transmittance": {"alpha": 1.2}})"), helio::RangeError);
  EXPECT_THROW(parse(R"({"altitude_transmittance": {"beta": 0.95}})"), helio::RangeError);
  try {
    parse(R"({"panel_area_m2": -1})");
  } catch (const helio::RangeError& e) {
    EXPECT_NE(std::string(e.what()).find("panel_area_m2"), std::string::npos);
  }
}

/// The message of what `solar_params_from_json` throws for `text` read as the "solar" object of
/// "city.json"; "" when it does not throw.
std::string solar_error(const char* text) {
  try {
    solar_params_from_json(nlohmann::json::parse(text), "city.json", "solar");
  } catch (const helio::Error& e) {
    return e.what();
  }
  return "";
}

TEST(Solar, BadFieldMessagesNameTheFieldsPath) {
  // Types and unknown keys: the strict reader's "source: dotted.path: problem".
  EXPECT_EQ(solar_error(R"({"cloud": {"extinction_per_m": "thick"}})"),
            "city.json: solar.cloud.extinction_per_m: must be a number");
  EXPECT_EQ(solar_error(R"({"altitude_transmittance": {"alfa": 0.9}})")
                .rfind("city.json: solar.altitude_transmittance.alfa: unknown key", 0),
            0u);
  EXPECT_EQ(solar_error(R"({"efficiency": true})"),
            "city.json: solar.efficiency: must be a number");
  // Ranges: the object's path, then the field below it.
  EXPECT_EQ(solar_error(R"({"cloud": {"base_m": 2000, "top_m": 1000}})"),
            "city.json: solar: cloud.top_m = 1000 must be >= cloud.base_m");
  EXPECT_EQ(solar_error(R"({"altitude_transmittance": {"beta": 0.95}})"),
            "city.json: solar: altitude_transmittance.beta = 0.95 must be in [0, alpha]");
  EXPECT_EQ(solar_error(R"({"panel_area_m2": -1})"),
            "city.json: solar: field 'panel_area_m2' = -1 must be >= 0 m^2");
  EXPECT_EQ(solar_error(R"({"cloud": null, "irradiance_model": "meinel"})"), "");
}

TEST(Solar, EnergyIntegration) {
  // Constant 22.8 W for 100 s = 2280 J.
  EXPECT_NEAR(integrate_energy_j([](double) { return 22.8; }, 0, 100, 4), 2280.0, 1e-9);
  // Simpson is exact for cubics: integral of t^3 over [0, 2] = 2^4 / 4 = 4.
  EXPECT_NEAR(integrate_energy_j([](double t) { return t * t * t; }, 0, 2, 2), 4.0, 1e-12);
  // Odd counts are rounded up: integral of sin over [0, pi] = 2, Simpson error ~ h^4.
  EXPECT_NEAR(integrate_energy_j([](double t) { return std::sin(t); }, 0, pi, 63), 2.0, 1e-6);
}
