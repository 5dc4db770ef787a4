// The plots of `helio plan` (docs/scenarios.md), drawn with the one plotting module (plot.hpp):
// the top view (buildings, optionally the shadow at departure, every path with a legend), the
// side view, the battery timeline, and the comparison of several planners (plan view, altitude
// and battery against time).
#pragma once

#include "helio/app/plot.hpp"
#include "helio/planning/plan.hpp"
#include "helio/planning/scenario.hpp"

#include <vector>

namespace helio::app {

/// Top view (x east right, y north up, equal scale): buildings, optionally the shadow at
/// departure sampled on a grid at the first path's mean altitude, and every path in its own
/// colour with its start and goal marked; legend: one entry per path.
plot::Figure top_view_plot(const planning::ScenarioWorld& world,
                           const std::vector<planning::PlanResult>& results,
                           shadow::UtcTime departure, bool draw_shadows);

/// Side view: altitude over distance along the path above the roof profile under the path
/// (highest occupied point, sampled), with the altitude band; sunlit and shaded legs apart.
plot::Figure side_view_plot(const planning::ScenarioWorld& world,
                            const planning::PlanResult& result,
                            const planning::VehicleParams& vehicle);

/// Battery (J) with E_min and the capacity, and the harvested solar power (W), against time.
plot::Figure timeline_plot(const planning::PlanResult& result,
                           const planning::VehicleParams& vehicle);

/// Comparison of planners: plan view (buildings, every found path in its own colour), altitude
/// and battery against time, the same colour per planner in all three panels.
plot::Figure compare_plot(const planning::ScenarioWorld& world,
                          const std::vector<planning::PlanResult>& results,
                          const planning::VehicleParams& vehicle);

}  // namespace helio::app
