// `plan`: a mission scenario without its world, planned on the served environment. Every
// PlanStatus is a result (docs/protocol.md, "plan"); errors are for malformed requests, the
// server's lattice limit and the per-request time limit only.
#include "method_table.hpp"

#include "helio/mapping/bundle.hpp"
#include "helio/mapping/georeference.hpp"
#include "helio/planning/plan.hpp"
#include "helio/planning/scenario.hpp"

#include <algorithm>
#include <cmath>

namespace helio::server::detail {
namespace {

using nlohmann::json;

/// A mission point in local metres. Not checked against the map: whether it is free is the
/// planner's answer (PlanStatus::StartOccupied / GoalOccupied), not a request error.
Eigen::Vector3d local_point(const planning::ScenarioPoint& p, const CityServices& services,
                            const char* field) {
  if (p.local) return *p.local;
  if (p.crs)
    invalid(std::string("params.") + field +
            ": 'crs' positions are for scenarios on a tiled city (give local metres or "
            "{\"lat\", \"lon\", \"h\"})");
  if (!services.bundle)
    invalid(std::string("params.") + field +
            ": geographic, but the server has no georeference (give local metres)");
  const mapping::Georeference geo("EPSG:4326", services.bundle->metadata.origin);
  return geo.geographic_to_local(*p.geo);
}

/// Lattice nodes the request would allocate (bounds / resolution within the altitude band);
/// the lattice is built before any time limit applies, so its size is bounded first.
double lattice_nodes(const shadow::Environment& env, const planning::PlanRequest& req) {
  const Eigen::AlignedBox3d b = env.bounds();
  const Eigen::Vector3d ext = b.sizes();
  const double zspan = std::max(
      0.0, std::min(req.vehicle.z_max_m, b.max().z()) - std::max(req.vehicle.z_min_m, b.min().z()));
  return std::floor(ext.x() / req.resolution_m + 1) * std::floor(ext.y() / req.resolution_m + 1) *
         std::floor(zspan / req.resolution_m + 1);
}

}  // namespace

void handle_plan(CallContext& c) {
  json scenario = json::object();
  for (const char* k : {"name", "description"})
    if (c.args.has(k)) scenario[k] = c.args.get<std::string>(k);
  for (const char* k : {"vehicle", "planning", "mission", "privacy"})
    if (c.args.has(k)) scenario[k] = c.args.get<json>(k);
  scenario["city"] = "(served)";  // marks a city scene; never opened (no load_world)
  const planning::MissionScenario sc =
      planning::parse_mission_scenario(scenario, "params", "/nonexistent");
  planning::PlanRequest req = sc.request;
  req.start = local_point(sc.start, c.services, "mission.start");
  req.goal = local_point(sc.goal, c.services, "mission.goal");
  const double nodes = lattice_nodes(c.env, req);
  if (!(nodes <= static_cast<double>(c.limits.max_plan_nodes)))
    invalid("params.planning.resolution_m: " + std::to_string(req.resolution_m) +
            " m gives about " + std::to_string(nodes) +
            " lattice nodes, more than the server's limit " +
            std::to_string(c.limits.max_plan_nodes));
  // The search stops at the smallest of the client's limit, --max-plan-time and what is left
  // of the request's time (the planners poll their wall clock from a start later than now,
  // so a search stopped by the request's time returns after its deadline). Then the reply is
  // the time-limit error; a search stopped by the client's own limits (time, expansions,
  // labels) or --max-plan-time is a "time_out" result.
  const double remaining = c.budget.remaining_s();
  if (!(remaining > 0)) time_limit(c.time_limit_message);
  req.limits.max_planning_time_s =
      std::min({req.limits.max_planning_time_s, c.limits.max_plan_time_s, remaining});
  const planning::PlanResult r = planning::plan(c.env, req);
  if (c.budget.expired()) time_limit(c.time_limit_message);
  c.result = planning::summary_json(r, sc.name, req.departure);
}

}  // namespace helio::server::detail
