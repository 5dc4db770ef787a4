// The reactive privacy baseline (privacy_baseline.hpp): the report's comparison flies the
// Savkin-Wang law with the no-fly zones as obstacles; here the avoidance layer's reactive mode
// does, and the planners' own cost function scores the result.
#include "helio/avoidance/privacy_baseline.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/mapping/units.hpp"
#include "helio/planning/plan.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace helio::avoidance {

DynamicScenario privacy_baseline_scenario(const planning::MissionScenario& mission) {
  if (!mission.request.privacy)
    throw RangeError(mission.file +
                     ": privacy: the scenario has no privacy regions, so there "
                     "is no privacy baseline to fly");
  const planning::PrivacyModel& pm = *mission.request.privacy;
  pm.validate(mission.file + ": privacy");
  DynamicScenario sc;
  sc.mission = mission;
  for (std::size_t j = 0; j < pm.centers.size(); ++j) {
    DynamicObstacle o;
    o.name = "no_fly_" + std::to_string(j);
    o.radius_m = pm.c1_m;
    o.start = pm.centers[j];
    sc.obstacles.push_back(o);
  }
  if (mission.start.local) sc.kinematics.altitude_m = mission.start.local->z();
  sc.kinematics.speed_mps = mission.request.vehicle.speed_mps;
  sc.sensor.v_fov_rad = deg_to_rad(10);
  return sc;
}

PrivacyBaseline fly_privacy_baseline(const planning::MissionScenario& mission,
                                     const planning::ScenarioWorld& world) {
  return fly_privacy_baseline(privacy_baseline_scenario(mission), world);
}

PrivacyBaseline fly_privacy_baseline(const DynamicScenario& sc,
                                     const planning::ScenarioWorld& world) {
  const planning::MissionScenario& mission = sc.mission;
  if (!mission.request.privacy)
    throw RangeError(mission.file + ": privacy: the scenario has no privacy regions");
  const planning::PrivacyModel& pm = *mission.request.privacy;
  PrivacyBaseline b;
  b.flight = simulate(sc, world, SimMode::Reactive);
  b.min_no_fly_margin_m = std::numeric_limits<double>::infinity();
  for (const auto& st : b.flight.steps) {
    const Eigen::Vector3d p(st.x, st.y, st.z);
    b.trajectory.push_back(p);
    for (const auto& c : pm.centers)
      b.min_no_fly_margin_m = std::min(b.min_no_fly_margin_m, (p - c).norm() - pm.c1_m);
    b.entered_no_fly = b.entered_no_fly || pm.no_fly(p);
  }
  for (std::size_t k = 0; k + 1 < b.flight.steps.size(); ++k)
    b.privacy_cost_flown_s += 0.5 * (b.flight.steps[k + 1].t - b.flight.steps[k].t) *
                              (pm.rate(b.trajectory[k]) + pm.rate(b.trajectory[k + 1]));
  // The planners' metric: plan() evaluates its paths in pieces of at most sqrt(3) x the
  // lattice resolution; the flown steps (v dt <= 1 m) are shorter than that already.
  const planning::PlanRequest req = planning::make_request(mission, world);
  const double piece = std::sqrt(3.0) * req.resolution_m;
  const planning::PathMetrics m =
      planning::evaluate_path(*world.env, req.vehicle, b.trajectory, req.departure, piece, &pm);
  b.privacy_cost_s = m.privacy_cost;
  b.path_length_m = m.path_length_m;
  b.flight_time_s = m.flight_time_s;
  return b;
}

}  // namespace helio::avoidance
