// What `helio simulate` writes: the per-step CSV, the summary JSON, and the SVG plots of
// sim_plots.hpp.
#include "helio/app/sim_output.hpp"

#include "helio/app/plan_output.hpp"
#include "helio/app/sim_plots.hpp"

#include "helio/avoidance/sensor.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <sstream>

namespace helio::app {

using avoidance::ControllerParams;
using avoidance::DynamicScenario;
using avoidance::SimResult;
using avoidance::SimStep;

namespace {

/// Millimetres (and millijoules, milliseconds): the replay stays small and exact enough.
double milli(double v) { return std::round(v * 1000.0) / 1000.0; }
nlohmann::json xyz(const Eigen::Vector3d& p) { return {milli(p.x()), milli(p.y()), milli(p.z())}; }
const char* mode_name(int mode) { return mode ? "reactive" : "tracking"; }

/// The run's known world as its sensor saw it (the simulator's caster: the prisms, or the city
/// mesh, over a ground plane at the map's floor).
std::shared_ptr<const avoidance::WorldCaster> known_caster(const planning::ScenarioWorld& world) {
  const double ground = world.env->bounds().min().z();
  if (world.prisms) return std::make_shared<avoidance::BoxCaster>(world.prisms->prisms, ground);
  if (world.bundle) return std::make_shared<avoidance::MeshCaster>(world.bundle->mesh, ground);
  return nullptr;
}

/// Per step, the returns of that step's sensor frame (empty between frames), see replay_json.
std::vector<nlohmann::json> replay_detections(const DynamicScenario& sc,
                                              const planning::ScenarioWorld& world,
                                              const SimResult& r) {
  std::vector<nlohmann::json> out(r.steps.size(), nlohmann::json::array());
  // The simulator scans at every `every`-th step (Perceiver in simulator.cpp).
  const long every = std::max(1L, std::lround(1.0 / (sc.sensor.rate_hz * sc.sim.dt_s)));
  const std::size_t frames = (r.steps.size() + std::size_t(every) - 1) / std::size_t(every);
  const std::size_t per_frame =
      std::max<std::size_t>(1, kReplayMaxDetections / std::max<std::size_t>(frames, 1));
  avoidance::RangeSensor sensor(sc.sensor, known_caster(world), sc.sim.seed);
  const shadow::Environment* known =
      r.mode == avoidance::SimMode::Reactive ? nullptr : world.env.get();
  for (std::size_t k = 0; k < r.steps.size(); k += std::size_t(every)) {
    const SimStep& st = r.steps[k];
    const auto frame = sensor.scan({st.x, st.y, st.z}, st.heading, sc.obstacles, st.t);
    std::vector<Eigen::Vector3d> kept;
    for (const auto& q : frame.cloud) {
      const Eigen::Vector3d p(q.x, q.y, q.z);
      if (known && known->clearance(p) < sc.perception.known_map_tolerance_m) continue;
      kept.push_back(p);
    }
    const std::size_t stride = (kept.size() + per_frame - 1) / per_frame;
    for (std::size_t i = 0; i < kept.size(); i += std::max<std::size_t>(stride, 1))
      out[k].push_back(xyz(kept[i]));
  }
  return out;
}

/// The unknown obstacles with their true centres at most ~500 times over the run.
nlohmann::json replay_obstacles(const DynamicScenario& sc, const SimResult& r) {
  nlohmann::json list = nlohmann::json::array();
  const std::size_t n = r.steps.size();
  const std::size_t stride = std::max<std::size_t>(1, (n + 499) / 500);
  for (const auto& o : sc.obstacles) {
    nlohmann::json track = nlohmann::json::array();
    for (std::size_t k = 0; k < n; k += stride)
      track.push_back({{"t_s", milli(r.steps[k].t)}, {"position", xyz(o.centre(r.steps[k].t))}});
    if (n > 0 && (n - 1) % stride != 0)
      track.push_back(
          {{"t_s", milli(r.steps.back().t)}, {"position", xyz(o.centre(r.steps.back().t))}});
    nlohmann::json j = {{"id", o.name}, {"track", std::move(track)}};
    if (o.shape == avoidance::ObstacleShape::Sphere) {
      j["shape"] = "sphere";
      j["radius_m"] = o.radius_m;
    } else {
      j["shape"] = "box";
      j["size_m"] = xyz(2.0 * o.half_extents);
    }
    list.push_back(std::move(j));
  }
  return list;
}

}  // namespace

nlohmann::json replay_json(const DynamicScenario& sc, const planning::ScenarioWorld& world,
                           const SimResult& r, const std::string& name) {
  const auto detections = replay_detections(sc, world, r);
  nlohmann::json steps = nlohmann::json::array(), switches = nlohmann::json::array();
  for (std::size_t k = 0; k < r.steps.size(); ++k) {
    const SimStep& st = r.steps[k];
    // The log's heading is counter-clockwise from east; the viewer's, as the protocol's
    // poses, from true north eastward.
    double heading_deg = std::fmod(90.0 - st.heading * 180.0 / std::numbers::pi, 360.0);
    if (heading_deg < 0) heading_deg += 360.0;
    steps.push_back({{"t_s", milli(st.t)},
                     {"position", xyz({st.x, st.y, st.z})},
                     {"heading_deg", milli(heading_deg)},
                     {"mode", mode_name(st.mode)},
                     {"battery_j", milli(st.battery_j)},
                     {"sunlit", st.sunlit},
                     {"detections", detections[k]}});
    if (k > 0 && st.mode != r.steps[k - 1].mode)
      switches.push_back({{"t_s", milli(st.t)},
                          {"from", mode_name(r.steps[k - 1].mode)},
                          {"to", mode_name(st.mode)}});
  }
  nlohmann::json path = nlohmann::json::array();
  for (const auto& w : r.plan) path.push_back(xyz({w.x(), w.y(), sc.kinematics.altitude_m}));
  return {{"scenario", name},
          {"mode", to_string(r.mode)},
          {"frame", "local ENU metres of the scenario's world"},
          {"dt_s", sc.sim.dt_s},
          {"steps", std::move(steps)},
          {"obstacles", replay_obstacles(sc, r)},
          {"mode_switches", std::move(switches)},
          {"outcome", to_string(r.outcome)},
          {"reason", r.reason},
          {"reached_goal", r.reached_goal},
          {"collisions", r.collisions},
          {"global_path", std::move(path)}};
}

void write_sim_files(const std::filesystem::path& dir, const DynamicScenario& sc,
                     const planning::ScenarioWorld& world, const SimResult& r,
                     const std::string& name) {
  std::ostringstream csv;
  csv << "t,x,y,z,heading,speed,turn_rate,mode,sensor,nearest,battery,sunlit\n";
  char b[256];
  for (const auto& st : r.steps) {
    std::snprintf(b, sizeof b, "%.3f,%.3f,%.3f,%.3f,%.5f,%.3f,%.5f,%s,%d,%.3f,%.3f,%d\n", st.t,
                  st.x, st.y, st.z, st.heading, st.speed, st.turn_rate,
                  st.mode ? "reactive" : "tracking", st.sensor, st.nearest_m, st.battery_j,
                  st.sunlit ? 1 : 0);
    csv << b;
  }
  write_text_file(dir / "steps.csv", csv.str());
  write_text_file(dir / "summary.json", r.summary_json(name).dump(2) + "\n");
  write_text_file(dir / "replay.json", replay_json(sc, world, r, name).dump() + "\n");
  sim_top_view_plot(world, r).write_svg(dir / "top_view.svg");
  sim_timeline_plot(r, sc.controller).write_svg(dir / "timeline.svg");
}

std::string compare_table(const std::vector<SimResult>& results) {
  std::ostringstream s;
  char b[256];
  std::snprintf(b, sizeof b, "%-9s %-13s %-5s %10s %14s %8s %10s %9s %10s\n", "mode", "outcome",
                "goal", "collisions", "min_clear_m", "time_s", "energy_J", "solar_J", "battery_J");
  s << b;
  for (const auto& r : results) {
    std::snprintf(b, sizeof b, "%-9s %-13s %-5s %10d %14.2f %8.1f %10.1f %9.1f %10.1f\n",
                  to_string(r.mode), to_string(r.outcome), r.reached_goal ? "yes" : "no",
                  r.collisions, std::isfinite(r.min_clearance_m) ? r.min_clearance_m : -1.0,
                  r.time_s, r.energy_used_j, r.solar_gained_j, r.battery_final_j);
    s << b;
  }
  return s.str();
}

void write_compare(const std::filesystem::path& dir, const planning::ScenarioWorld& world,
                   const std::vector<SimResult>& results, const std::string& name,
                   const ControllerParams& controller) {
  nlohmann::json list = nlohmann::json::array();
  for (const auto& r : results) list.push_back(r.summary_json(name));
  write_text_file(dir / "compare.json", list.dump(2) + "\n");
  write_text_file(dir / "compare.txt", compare_table(results));
  sim_compare_plot(world, results, controller).write_svg(dir / "compare.svg");
}

}  // namespace helio::app
