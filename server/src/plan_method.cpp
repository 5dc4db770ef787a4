// `plan`: a mission scenario without its world, planned on the served environment. Every
// PlanStatus is a result (docs/protocol.md, "plan"); errors are for malformed requests, the
// server's lattice limit and the per-request time limit only.
#include "method_table.hpp"

#include "helio/mapping/bundle.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/mapping/georeference.hpp"
#include "helio/planning/energy_planners.hpp"
#include "helio/planning/plan.hpp"
#include "helio/planning/scenario.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

namespace helio::server::detail {
namespace {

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

/// The search stops at the smallest of the client's limit, --max-plan-time and what is left
/// of the request's time (the planners poll their wall clock from a start later than now, so
/// a search stopped by the request's time returns after its deadline). Then the reply is the
/// time-limit error; a search stopped by the client's own limits (time, expansions, labels)
/// or --max-plan-time is a "time_out" result.
void cap_search_time(CallContext& c, planning::PlanRequest& req) {
  const double remaining = c.budget.remaining_s();
  if (!(remaining > 0)) time_limit(c.time_limit_message);
  req.limits.max_planning_time_s =
      std::min({req.limits.max_planning_time_s, c.limits.max_plan_time_s, remaining});
}

/// The scenario of a `plan` request: its sections, without a world.
planning::MissionScenario request_scenario(const CallContext& c) {
  nlohmann::json scenario = nlohmann::json::object();
  for (const char* k : {"name", "description"})
    if (c.args.has(k)) scenario[k] = c.args.get<std::string>(k);
  for (const char* k : {"vehicle", "planning", "mission", "privacy"})
    if (c.args.has(k)) scenario[k] = c.args.get<nlohmann::json>(k);
  scenario["city"] = "(served)";  // marks a city scene; never opened (no load_world)
  return planning::parse_mission_scenario(scenario, "params", "/nonexistent");
}

/// A mission point of a served city, in its coordinates (the city's CRS).
Eigen::Vector3d served_city_point(const planning::ScenarioPoint& p, const CityServices& services,
                                  const char* field) {
  if (p.local)
    invalid(std::string("params.") + field +
            ": local metres [x, y, z] are not a position in a served city; give "
            "{\"crs\": [easting, northing, height]} or {\"lat\", \"lon\", \"h\"}");
  if (p.crs) return *p.crs;
  try {
    return services.from_wgs84({p.geo->lat_deg, p.geo->lon_deg, p.geo->h_m});
  } catch (const Error& e) {
    invalid(std::string("params.") + field + ": " + e.what());
  }
}

/// The served city's default growth of the start-goal box, m (docs/protocol.md).
constexpr double kDefaultCityMarginM = 200;
/// Largest margin_m accepted, m: past it the box is most of a city and a search could
/// wander over it until the time limit.
constexpr double kMaxCityMarginM = 5000;

/// `plan` on a tiled city: in the frame of the start's tile, restricted to the box of start
/// and goal grown by margin_m, on a lazy lattice (blocks evaluated as the search reaches
/// them, so memory follows the region explored and the node limit does not apply); the path
/// comes back in the city's CRS.
void plan_on_city(CallContext& c, const planning::MissionScenario& sc) {
  planning::PlanRequest req = sc.request;
  const Eigen::Vector3d start = served_city_point(sc.start, c.services, "mission.start");
  const Eigen::Vector3d goal = served_city_point(sc.goal, c.services, "mission.goal");
  double margin = kDefaultCityMarginM;
  if (c.args.has("margin_m")) margin = c.args.get<double>("margin_m");
  if (!(margin >= 0 && margin <= kMaxCityMarginM))
    invalid("params.margin_m: must be in [0, " + std::to_string(kMaxCityMarginM) + "] m (got " +
            std::to_string(margin) + ")");
  double horizon = req.limits.max_flight_time_s;
  if (!(horizon > 0)) horizon = planning::derived_horizon_s(req.vehicle);
  if (!std::isfinite(horizon)) horizon = 0;  // no bound known: the departure only
  MissionFrame f;
  try {
    f = c.services.mission_frame(start, goal, margin, req.departure, horizon);
  } catch (const Error& e) {
    invalid(std::string("params.mission: ") + e.what());
  }
  req.start = f.from_served(start);
  req.goal = f.from_served(goal);
  // The band is given in the served heights; the frame's heights differ from them by the
  // Earth's curvature away from its origin, so it is converted at the mission's midpoint and
  // widened to hold start and goal when their served heights are inside it (else a point on
  // the band's floor would fall out of it by the curvature: centimetres).
  const Eigen::Vector3d mid = 0.5 * (start + goal);
  const double z_min = req.vehicle.z_min_m, z_max = req.vehicle.z_max_m;
  req.vehicle.z_min_m = f.from_served({mid.x(), mid.y(), z_min}).z();
  req.vehicle.z_max_m = f.from_served({mid.x(), mid.y(), z_max}).z();
  for (const auto& [served, local] : {std::pair{start, req.start}, std::pair{goal, req.goal}})
    if (served.z() >= z_min && served.z() <= z_max) {
      req.vehicle.z_min_m = std::min(req.vehicle.z_min_m, local.z());
      req.vehicle.z_max_m = std::max(req.vehicle.z_max_m, local.z());
    }
  cap_search_time(c, req);
  if (req.privacy) req.privacy->validate("params.privacy");  // named as the client sent it
  req.lazy_lattice = true;
  const planning::PlanResult r = planning::plan(*f.env, req);
  if (c.budget.expired()) time_limit(c.time_limit_message);
  c.result = planning::summary_json(r, sc.name, req.departure);
  for (auto& v : c.result["path"]) {
    const auto& p = v["position"];
    const auto crs = f.to_served({p[0].get<double>(), p[1].get<double>(), p[2].get<double>()});
    if (!crs) throw RequestError{error_code::kInternalError, "plan: a path vertex in no tile"};
    v["position"] = {crs->x(), crs->y(), crs->z()};
  }
  c.result["frame"] = {{"crs", f.crs}, {"tile", f.tile}};
}

}  // namespace

void handle_plan(CallContext& c) {
  const planning::MissionScenario sc = request_scenario(c);
  if (c.services.mission_frame) return plan_on_city(c, sc);
  if (c.args.has("margin_m"))
    invalid("params.margin_m: only for a plan on a served city (this server serves a bundle)");
  planning::PlanRequest req = sc.request;
  req.start = local_point(sc.start, c.services, "mission.start");
  req.goal = local_point(sc.goal, c.services, "mission.goal");
  const double nodes = lattice_nodes(c.env, req);
  if (!(nodes <= static_cast<double>(c.limits.max_plan_nodes)))
    invalid("params.planning.resolution_m: " + std::to_string(req.resolution_m) +
            " m gives about " + std::to_string(nodes) +
            " lattice nodes, more than the server's limit " +
            std::to_string(c.limits.max_plan_nodes));
  cap_search_time(c, req);
  const planning::PlanResult r = planning::plan(c.env, req);
  if (c.budget.expired()) time_limit(c.time_limit_message);
  c.result = planning::summary_json(r, sc.name, req.departure);
}

}  // namespace helio::server::detail
