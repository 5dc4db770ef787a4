// Opening a city world: a bundle directory (or a city file imported in memory), its optional
// shadow atlas, and the shadow::LocalEnvironment over them. One policy for every caller:
// `helio serve`, `helio query BUNDLE`, scenario files (`helio plan`, `helio simulate`) and the
// bundles of `helio plan --map` (docs/world.md).
//
// The policy (environment_options):
//  - Sun window (the 60 s SunCache of LocalEnvironment): with an atlas that has slots, the
//    atlas's first slot - 1 h .. its last slot + 1 h; else, with a departure, departure - 1 h
//    .. departure + 6 h + 1 h; else none (every sun(t) runs the ERFA chain). A fixed sun
//    replaces the ephemeris and needs no window. Outside the window sun(t) runs ERFA too, so
//    the window changes speed, never answers beyond the cache's interpolation error.
//  - Clearance: capped at max_clearance_m (default: LocalEnvironmentOptions', 20 m). The
//    clearance map covers the map box; when the caller flies an altitude band, only the band
//    widened by the cap on both sides (the lattice never asks elsewhere, and a point farther
//    than the cap from the band cannot change an answer inside it).
//  - An atlas must belong to the bundle (same bundle id), else InputError.
#pragma once

#include "helio/mapping/bundle.hpp"
#include "helio/planning/scenario.hpp"
#include "helio/server/protocol.hpp"
#include "helio/shadow/local_environment.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstddef>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace helio::app {

/// Margin of the sun window on either side of the span of interest, seconds.
inline constexpr double kSunWindowMarginS = 3600.0;
/// Span of interest after a mission's departure when there is no atlas, seconds.
inline constexpr double kMissionSunSpanS = 6 * 3600.0;

/// Where a city world comes from.
struct WorldSource {
  std::filesystem::path bundle;       ///< Bundle directory; used when it holds metadata.json.
  std::filesystem::path import_file;  ///< City file imported in memory when there is no bundle.
  double import_resolution_m = 2.0;   ///< Voxel size of that import, metres.
  std::filesystem::path atlas;        ///< Shadow atlas of the bundle; empty: none.
  shadow::ShadowMode shadow_mode = shadow::ShadowMode::atlas;
};

/// An altitude band, local metres.
struct AltitudeBand {
  double z_min_m = 0;
  double z_max_m = 0;
};

/// What the world is opened for; environment_options turns it into the environment's options.
struct WorldUse {
  std::optional<shadow::UtcTime> departure;      ///< Mission departure (sun window, no atlas).
  std::optional<Eigen::Vector3d> fixed_sun_enu;  ///< Unit vector towards the sun, local ENU.
  shadow::SolarParams solar;                     ///< Panel model of solar_power().
  std::optional<AltitudeBand> altitude_band;     ///< Band flown; none: the whole map (servers).
  double max_clearance_m = shadow::LocalEnvironmentOptions{}.max_clearance_m;  ///< Cap, metres.
};

/// An opened city world.
struct World {
  std::shared_ptr<const mapping::CityBundle> bundle;
  std::shared_ptr<const shadow::LocalEnvironment> env;
  server::BundleInfo info;  ///< What the server's info method answers.
  std::string note;         ///< Where the world came from (for humans).
  /// Mesh and origin for the server's raycast, shadow_volume and plan; whether the
  /// environment's clearance map is built yet (so the server knows when clearance is slow).
  server::CityServices services() const {
    return server::CityServices{bundle, [e = env] { return !e || e->clearance_ready(); }};
  }
};

/// The policy above: options of the LocalEnvironment over a map with bounds `map_bounds`,
/// with `atlas` (may be null) and `use`. Pure; tested on its own.
shadow::LocalEnvironmentOptions environment_options(const Eigen::AlignedBox3d& map_bounds,
                                                    const shadow::Atlas* atlas, const WorldUse& use,
                                                    shadow::ShadowMode shadow_mode);

/// Loads the bundle (or imports source.import_file in memory when source.bundle holds no
/// bundle; air is mapped up to the altitude band's top) and the atlas, and builds the
/// environment by the policy. The exact shadow tree and the clearance map are built on first
/// use. Throws InputError: no bundle and no import file, a missing file, an atlas of another
/// bundle.
World open_world(const WorldSource& source, const WorldUse& use = {});

/// A scenario's world: planning::prism_world for prism scenes, else open_world with the
/// scenario's city (WorldSource from "city"), departure, fixed sun, solar model and the
/// vehicle's altitude band. Throws InputError naming the scenario file and the field.
///
/// A tiled city ("city": {"city": DIR}, docs/city.md "Planning on a city"): a CityEnvironment
/// over DIR (and its city atlas), seen from the frame of the tile holding the start
/// (CityMissionEnvironment; ScenarioWorld::origin is that tile's origin, ::crs the city's);
/// start and goal must be {"crs": ...} or WGS 84 points in a tile of the city (InputError
/// naming the field otherwise); with city.margin_m the planning box is the box of start and
/// goal grown by it horizontally, else the whole city.
planning::ScenarioWorld load_world(const planning::MissionScenario& scenario);

/// Tiles a scenario on a tiled city keeps open at once (CityEnvironmentOptions::max_open_tiles).
inline constexpr std::size_t kCityPlanOpenTiles = 16;
/// Margin of the plots of a mission across a tiled city around its paths, metres.
inline constexpr double kCityPlotMarginM = 100.0;
/// The world for a scenario's plots: on a tiled city, restricted to the box of the results'
/// paths grown by margin_m horizontally (plots sample their world's whole bounds, which on a
/// city would open every tile); any other world as is.
planning::ScenarioWorld plot_world(const planning::ScenarioWorld& world,
                                   const std::vector<planning::PlanResult>& results,
                                   double margin_m = kCityPlotMarginM);

}  // namespace helio::app
