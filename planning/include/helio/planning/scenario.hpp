// Mission scenario files (docs/scenarios.md): a world (the synthetic prism scene of
// prism_scene.hpp, or a city bundle / a city file imported in memory, with an optional shadow
// atlas), the sun (a real date and time, or a fixed sun), the vehicle, the mission and the
// planner. Compatible with assets/scenarios/report_*.json. This layer parses the file and
// builds prism worlds; a city world is opened by the app layer (helio/app/world.hpp,
// app::load_world), which owns importing cities and opening atlases.
#pragma once

#include "helio/mapping/bundle.hpp"
#include "helio/planning/plan.hpp"
#include "helio/planning/prism_scene.hpp"
#include "helio/shadow/environment.hpp"
#include "helio/shadow/shadow_mode.hpp"
#include "helio/shadow/solar.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json_fwd.hpp>

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace helio::planning {

/// A city given by a bundle directory and/or a city file imported in memory, or a tiled city
/// (a directory of tile bundles, docs/city.md; then bundle and import_file are empty).
struct CitySource {
  std::filesystem::path city;  ///< Tiled city directory (resolved); empty: none.
  /// Tiled city: plan only inside the box of start and goal grown by this horizontally, metres.
  std::optional<double> margin_m;
  std::filesystem::path bundle;       ///< Bundle directory (resolved); empty: none.
  std::filesystem::path import_file;  ///< City file to import when `bundle` does not exist.
  double import_resolution_m = 2.0;   ///< Voxel size of the in-memory import, metres.
  std::filesystem::path atlas;        ///< Shadow atlas file or city atlas dir; empty: none.
  shadow::ShadowMode shadow_mode = shadow::ShadowMode::atlas;
};

/// A mission position: local ENU metres, geographic (degrees; height in the city's datum), or
/// a tiled city's CRS ({"crs": [easting, northing, height]}, metres).
struct ScenarioPoint {
  std::optional<Eigen::Vector3d> local;
  std::optional<mapping::GeoPoint> geo;
  std::optional<Eigen::Vector3d> crs;
};

/// A parsed scenario file. Paths in it are relative to the file's directory.
struct MissionScenario {
  std::string file;  ///< As given (for messages).
  std::string name, description;
  std::optional<PrismSceneConfig> prisms;        ///< Synthetic scene ("bounds"/"prisms"/"sun").
  std::optional<CitySource> city;                ///< Real city ("city").
  std::optional<Eigen::Vector3d> fixed_sun_enu;  ///< City scenes: "sun": {"direction": ...}.
  bool departure_given = false;                  ///< mission.departure[_unix_s] present.
  shadow::SolarParams solar;  ///< City scenes' solar_power model (vehicle panel + "solar").
  ScenarioPoint start, goal;
  /// Vehicle, departure, resolution, clearance, objective, planner, time model, limits,
  /// privacy; start/goal are filled by make_request().
  PlanRequest request;
};

/// Reads a scenario JSON object (the one strict reader, helio/mapping/json_reader.hpp).
/// `source` names it in messages ("scenario.json: vehicle.speed_mps: must be ..."); relative
/// paths are resolved against base_dir. Throws InputError (missing or unknown keys, wrong
/// types) or RangeError (bad values, E_min above capacity, unknown planner).
MissionScenario parse_mission_scenario(const nlohmann::json& scenario, const std::string& source,
                                       const std::filesystem::path& base_dir);
/// Reads and parses a scenario file (InputError for malformed JSON, with its line).
MissionScenario load_mission_scenario(const std::filesystem::path& file);

/// The world a scenario plans in.
struct ScenarioWorld {
  std::shared_ptr<const shadow::Environment> env;
  std::optional<PrismSceneConfig> prisms;             ///< Synthetic scene, for plots.
  std::shared_ptr<const mapping::CityBundle> bundle;  ///< City scene (mesh for plots).
  std::optional<mapping::GeoPoint> origin;  ///< Georeference of local (0,0,0); none: synthetic.
  std::string crs;   ///< CRS of {"crs": ...} mission points (a tiled city's); empty: none.
  std::string note;  ///< Where the world came from (for humans).
};

/// The world of a prism scene (the synthetic scene of prism_scene.hpp). City scenes are opened
/// by app::load_world (helio/app/world.hpp).
ScenarioWorld prism_world(const PrismSceneConfig& prisms);

/// The plan request of the scenario with start and goal resolved to local metres. Only
/// resolves: a point outside the map, the altitude band, in a building or a no-fly zone is
/// plan()'s StartOccupied / GoalOccupied. Throws RangeError naming the field only when a
/// geographic point is given without a georeference.
PlanRequest make_request(const MissionScenario& scenario, const ScenarioWorld& world);

/// "energy", "time", "distance" (or "length"), "privacy"; throws RangeError naming `where`.
Objective parse_objective(const std::string& name, const std::string& where);
/// Planners worth comparing on a request (PlannerInfo::compared in the registry: all but the
/// lattice baselines astar_heap and dijkstra); privacy_dp only with a privacy model.
std::vector<std::string> applicable_planners(const PlanRequest& request);

}  // namespace helio::planning
