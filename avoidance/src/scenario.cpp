// Dynamic scenario files: a mission scenario (read by the planning parser) plus the
// "avoidance" object of docs/avoidance.md, parsed here.
#include "helio/avoidance/simulator.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/mapping/json_reader.hpp"
#include "helio/mapping/units.hpp"

#include <nlohmann/json.hpp>

#include <numbers>

namespace helio::avoidance {
namespace {

using nlohmann::json;

/// Reads `key` in degrees into `out` in radians.
void read_degrees(const JsonReader& r, std::string_view key, double& out) {
  double deg = rad_to_deg(out);
  if (r.read(key, deg)) out = deg_to_rad(deg);
}

DynamicObstacle parse_obstacle(const JsonReader& f) {
  DynamicObstacle o;
  f.read("name", o.name);
  f.read_choice("shape", o.shape, {{"sphere", ObstacleShape::Sphere}, {"box", ObstacleShape::Box}});
  f.read("radius_m", o.radius_m);
  Eigen::Vector3d v;
  if (f.read("size_m", v)) o.half_extents = 0.5 * v;
  if (!f.has("start")) f.input_error("start", "missing (centre at t = 0, [x, y, z] local m)");
  f.read("start", o.start);
  if (f.read("velocity", o.velocity)) o.motion = ObstacleMotion::ConstantVelocity;
  if (f.has("waypoints")) {
    if (o.motion == ObstacleMotion::ConstantVelocity)
      f.input_error("", "give velocity or waypoints, not both");
    const json& w = f.array("waypoints");
    for (std::size_t i = 0; i < w.size(); ++i)
      o.waypoints.push_back(
          json_vec3(w[i], f.source(), f.path_of("waypoints") + "[" + std::to_string(i) + "]"));
    o.motion = ObstacleMotion::Waypoints;
  }
  f.read("speed_mps", o.speed_mps);
  f.read("loop", o.loop);
  if (o.name.empty()) o.name = f.path_of("");
  o.validate(f.where(""));
  return o;
}

/// The field that reads `key` in degrees into the member `Member` in radians.
template <auto Member>
auto degrees_field(std::string_view key) {
  return JsonField<MemberClass<Member>>{
      key, [](const JsonReader& r, const JsonField<MemberClass<Member>>& f,
              MemberClass<Member>& out) { read_degrees(r, f.key, out.*Member); }};
}

// The objects of "avoidance" (docs/avoidance.md), one row a key: allowed keys and reads.
const std::vector<JsonField<KinematicsParams>> kKinematicsFields{
    json_field<&KinematicsParams::speed_mps>("speed_mps"),
    json_field<&KinematicsParams::v_min_mps>("v_min_mps"),
    json_field<&KinematicsParams::v_max_mps>("v_max_mps"),
    degrees_field<&KinematicsParams::u_max_rad_s>("u_max_deg_s"),
    json_field<&KinematicsParams::altitude_m>("altitude_m"),
    json_field<&KinematicsParams::body_radius_m>("body_radius_m")};

const std::vector<JsonField<SensorParams>> kSensorFields{
    json_field<&SensorParams::range_m>("range_m"),
    degrees_field<&SensorParams::h_fov_rad>("h_fov_deg"),
    degrees_field<&SensorParams::v_fov_rad>("v_fov_deg"),
    json_field<&SensorParams::h_rays>("h_rays"),
    json_field<&SensorParams::v_rays>("v_rays"),
    json_field<&SensorParams::rate_hz>("rate_hz"),
    json_field<&SensorParams::range_noise_m>("range_noise_m"),
    json_field<&SensorParams::dropout>("dropout")};

const std::vector<JsonField<PerceptionParams>> kPerceptionFields{
    json_field<&PerceptionParams::voxel_leaf_m>("voxel_leaf_m"),
    json_field<&PerceptionParams::known_map_tolerance_m>("known_map_tolerance_m"),
    json_field<&PerceptionParams::cluster_tolerance_m>("cluster_tolerance_m"),
    json_field<&PerceptionParams::min_cluster_points>("min_cluster_points"),
    json_field<&PerceptionParams::max_cluster_input>("max_cluster_input"),
    json_field<&PerceptionParams::gate_m>("gate_m"),
    json_field<&PerceptionParams::max_missed_frames>("max_missed_frames"),
    json_field<&PerceptionParams::max_unseen_s>("max_unseen_s"),
    json_field<&PerceptionParams::process_noise>("process_noise"),
    json_field<&PerceptionParams::measurement_noise_m>("measurement_noise_m")};

const std::vector<JsonField<ControllerParams>> kControllerFields{
    json_field<&ControllerParams::lookahead_m>("lookahead_m"),
    degrees_field<&ControllerParams::alpha_safe_rad>("alpha_safe_deg"),
    degrees_field<&ControllerParams::theta_rad>("theta_deg"),
    json_field<&ControllerParams::trigger_distance_m>("trigger_distance_m"),
    json_field<&ControllerParams::safety_distance_m>("safety_distance_m"),
    json_field<&ControllerParams::obstacle_speed_bound_mps>("obstacle_speed_bound_mps"),
    degrees_field<&ControllerParams::heading_tolerance_rad>("heading_tolerance_deg"),
    json_field<&ControllerParams::replan_distance_m>("replan_distance_m"),
    json_field<&ControllerParams::replan_interval_s>("replan_interval_s"),
    json_field<&ControllerParams::goal_tolerance_m>("goal_tolerance_m"),
    json_field<&ControllerParams::building_veto_step_m>("building_veto_step_m"),
    json_field<&ControllerParams::long_way_clearance_fraction>("long_way_clearance_fraction"),
    degrees_field<&ControllerParams::guard_probe_near_rad>("guard_probe_near_deg"),
    degrees_field<&ControllerParams::guard_probe_far_rad>("guard_probe_far_deg"),
    json_field<&ControllerParams::guard_probe_step_m>("guard_probe_step_m")};

const std::vector<JsonField<SimParams>> kSimulationFields{
    json_field<&SimParams::dt_s>("dt_s"),
    json_field<&SimParams::max_time_s>("max_time_s"),
    json_field<&SimParams::solar_interval_s>("solar_interval_s"),
    json_field<&SimParams::seed>("seed"),
    json_field<&SimParams::velocity_error_min_hits>("velocity_error_min_hits"),
    json_field<&SimParams::velocity_error_gate_m>("velocity_error_gate_m")};

void read_obstacles(const JsonReader& av, const JsonField<DynamicScenario>& f,
                    DynamicScenario& sc) {
  const std::string_view key = f.key;
  if (!av.has(key)) return;
  const json& obs = av.array(key);
  for (std::size_t i = 0; i < obs.size(); ++i)
    sc.obstacles.push_back(parse_obstacle(
        JsonReader(obs[i], av.source(), av.path_of(key) + "[" + std::to_string(i) + "]",
                   {"name", "shape", "radius_m", "size_m", "start", "velocity", "waypoints",
                    "speed_mps", "loop"})));
}

/// The "avoidance" object (all parts optional).
const std::vector<JsonField<DynamicScenario>> kAvoidanceFields{
    object_field<&DynamicScenario::kinematics, kKinematicsFields>("kinematics"),
    object_field<&DynamicScenario::sensor, kSensorFields>("sensor"),
    object_field<&DynamicScenario::perception, kPerceptionFields>("perception"),
    object_field<&DynamicScenario::controller, kControllerFields>("controller"),
    object_field<&DynamicScenario::sim, kSimulationFields>("simulation"),
    {"obstacles", read_obstacles}};

}  // namespace

const char* to_string(SimMode m) {
  switch (m) {
    case SimMode::Hybrid:
      return "hybrid";
    case SimMode::Reactive:
      return "reactive";
    case SimMode::Global:
      return "global";
  }
  return "?";
}

SimMode parse_sim_mode(const std::string& name, const std::string& where) {
  if (name == "hybrid") return SimMode::Hybrid;
  if (name == "reactive") return SimMode::Reactive;
  if (name == "global") return SimMode::Global;
  throw RangeError(where + ": unknown mode '" + name + "' (hybrid, reactive or global)");
}

const char* to_string(SimOutcome o) {
  switch (o) {
    case SimOutcome::ReachedGoal:
      return "reached_goal";
    case SimOutcome::Timeout:
      return "timeout";
    case SimOutcome::NoPlan:
      return "no_plan";
  }
  return "?";
}

DynamicScenario parse_dynamic_scenario(const json& j, const std::string& source,
                                       const std::filesystem::path& base_dir) {
  if (!j.is_object()) throw InputError(source + ": must be a JSON object");
  DynamicScenario sc;
  json mission = j;  // the rest is a mission scenario for the planning reader
  mission.erase("avoidance");
  sc.mission = planning::parse_mission_scenario(mission, source, base_dir);
  const json none = json::object();
  const JsonReader av(j.contains("avoidance") ? j["avoidance"] : none, source, "avoidance",
                      keys_of(kAvoidanceFields));
  read_fields(av, kAvoidanceFields, sc);
  const bool altitude_given = j.contains("avoidance") && j["avoidance"].contains("kinematics") &&
                              j["avoidance"]["kinematics"].contains("altitude_m");
  // Fixed altitude (the report's model): the mission's start height unless given; the
  // planner's altitude band is that one layer.
  if (!altitude_given && sc.mission.start.local)
    sc.kinematics.altitude_m = sc.mission.start.local->z();
  for (auto* pt : {&sc.mission.start, &sc.mission.goal})
    if (pt->local) pt->local->z() = sc.kinematics.altitude_m;
  sc.mission.request.vehicle.z_min_m = sc.mission.request.vehicle.z_max_m =
      sc.kinematics.altitude_m;
  const std::string w = source + ": avoidance";
  sc.kinematics.validate(w + ".kinematics");
  sc.sensor.validate(w + ".sensor");
  sc.perception.validate(w + ".perception");
  sc.controller.validate(w + ".controller");
  sc.sim.validate(w + ".simulation");
  if (sc.kinematics.v_max_mps <= sc.controller.obstacle_speed_bound_mps)
    throw RangeError(w +
                     ".controller.obstacle_speed_bound_mps: V must be below v_max "
                     "(report Assumption 2: v_o_max < V < v_max)");
  return sc;
}

DynamicScenario load_dynamic_scenario(const std::filesystem::path& file) {
  return parse_dynamic_scenario(read_json_file(file), file.string(), file.parent_path());
}

}  // namespace helio::avoidance
