// open_world: bundle (or in-memory import) + atlas -> shadow::LocalEnvironment, by one policy
// for the server, `helio query`, scenarios and quick maps (world.hpp, docs/world.md).
#include "helio/app/world.hpp"

#include "helio/app/city_environment.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/planning/energy_planners.hpp"
#include "helio/shadow/atlas.hpp"
#include "helio/shadow/time.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>
#include <utility>

namespace helio::app {
namespace fs = std::filesystem;

shadow::LocalEnvironmentOptions environment_options(const Eigen::AlignedBox3d& map_bounds,
                                                    const shadow::Atlas* atlas, const WorldUse& use,
                                                    shadow::ShadowMode shadow_mode) {
  shadow::LocalEnvironmentOptions o;
  o.shadow_mode = shadow_mode;
  o.solar = use.solar;
  o.fixed_sun_enu = use.fixed_sun_enu;
  o.max_clearance_m = use.max_clearance_m;
  // Sun positions for the span of interest come from the cache instead of the ERFA chain.
  std::optional<std::pair<double, double>> span;  // unix seconds
  if (atlas && atlas->slot_count() > 0)
    span.emplace(atlas->slot(0).time.unix_s, atlas->slot(atlas->slot_count() - 1).time.unix_s);
  else if (use.departure)
    span.emplace(use.departure->unix_s, use.departure->unix_s + kMissionSunSpanS);
  if (span && !use.fixed_sun_enu) {
    o.sun_window_start = shadow::UtcTime{span->first - kSunWindowMarginS};
    o.sun_window_s = span->second - span->first + 2 * kSunWindowMarginS;
  }
  // Clearance only where the caller flies: the altitude band plus the cap on either side.
  if (use.altitude_band) {
    Eigen::AlignedBox3d cb = map_bounds;
    cb.min().z() = std::max(map_bounds.min().z(), use.altitude_band->z_min_m - o.max_clearance_m);
    cb.max().z() = std::min(map_bounds.max().z(), use.altitude_band->z_max_m + o.max_clearance_m);
    if (!cb.isEmpty()) o.clearance_box = cb;
  }
  return o;
}

namespace {

std::shared_ptr<mapping::CityBundle> load_or_import(const WorldSource& s, const WorldUse& use,
                                                    std::string& note) {
  if (!s.bundle.empty() && fs::exists(s.bundle / "metadata.json")) {
    note = "bundle " + s.bundle.string();
    return std::make_shared<mapping::CityBundle>(mapping::load_bundle(s.bundle));
  }
  if (s.import_file.empty()) {
    if (s.bundle.empty()) throw InputError("open world: no bundle and no city file to import");
    // load_bundle names what is missing (the directory, or its metadata.json).
    return std::make_shared<mapping::CityBundle>(mapping::load_bundle(s.bundle));
  }
  if (!fs::exists(s.import_file))
    throw InputError(s.import_file.string() + ": city file does not exist");
  mapping::ImportRequest ir;
  ir.sources.push_back(s.import_file);
  ir.voxelize.resolution_m = s.import_resolution_m;
  // Map air up to the top of the altitude band so every lattice node is in the map.
  if (use.altitude_band)
    ir.voxelize.air_above_m = std::max(ir.voxelize.air_above_m, use.altitude_band->z_max_m);
  note = "imported in memory from " + s.import_file.string();
  return std::make_shared<mapping::CityBundle>(mapping::import_city(ir));
}

}  // namespace

World open_world(const WorldSource& source, const WorldUse& use) {
  World w;
  auto bundle = load_or_import(source, use, w.note);
  if (!bundle->occupancy)
    throw InputError(source.bundle.string() + ": bundle has no occupancy map");
  std::optional<shadow::Atlas> atlas;
  if (!source.atlas.empty())
    atlas.emplace(shadow::Atlas::open(source.atlas, bundle->metadata.bundle_id));
  const auto o = environment_options(bundle->occupancy->bounds(), atlas ? &*atlas : nullptr, use,
                                     source.shadow_mode);
  if (atlas && atlas->slot_count() > 0)  // read before the environment takes the atlas
    w.info.atlas_slots = {atlas->slot_count(), atlas->slot(0).time,
                          atlas->slot(atlas->slot_count() - 1).time, atlas->step_s()};
  w.bundle = bundle;
  w.env = std::make_shared<shadow::LocalEnvironment>(bundle, o, std::move(atlas));
  const auto& m = bundle->metadata;
  w.info.bundle_id = m.bundle_id;
  w.info.crs = m.crs;
  w.info.origin_lat_deg = m.origin.lat_deg;
  w.info.origin_lon_deg = m.origin.lon_deg;
  w.info.origin_h_m = m.origin.h_m;
  w.info.resolution_m = m.resolution_m;
  w.info.atlas = source.atlas.empty() ? std::string() : source.atlas.filename().string();
  if (!source.atlas.empty()) w.note += " with atlas " + source.atlas.string();
  return w;
}

namespace {

/// A mission point of a tiled-city scene in the city's CRS; InputError naming the field for
/// local metres (the planning frame is chosen from the start, the user cannot know it) and for
/// a point in no tile.
Eigen::Vector3d city_point(const planning::ScenarioPoint& p, const CityEnvironment& city,
                           const std::string& where) {
  const std::string& crs = city.manifest().crs;
  if (p.local)
    throw InputError(where +
                     ": local metres [x, y, z] are not a position in a tiled city; give "
                     "{\"crs\": [easting, northing, height]} (" +
                     crs + ") or {\"lat\", \"lon\", \"h\"} (WGS 84)");
  Eigen::Vector3d q;
  if (p.crs) {
    q = *p.crs;
  } else {
    try {
      q = city.from_wgs84({p.geo->lat_deg, p.geo->lon_deg, p.geo->h_m});
    } catch (const Error& e) {
      throw InputError(where + ": " + e.what());
    }
  }
  if (!city.tile_at(q.x(), q.y())) {
    const Eigen::AlignedBox3d b = city.bounds();
    std::ostringstream os;
    os.precision(10);
    os << where << ": (" << q.x() << ", " << q.y() << ") in " << crs
       << " is in no tile of the city " << city.city_dir().string() << " (its tiles lie in x "
       << b.min().x() << " .. " << b.max().x() << ", y " << b.min().y() << " .. " << b.max().y()
       << ")";
    throw InputError(os.str());
  }
  return q;
}

/// A flight on a city atlas must stay in the atlas's time range (its first slot - step/2 to
/// its last slot + step/2): outside it no unit answers the time and each tile falls back to
/// its first unit's environment, whose atlas does not hold it. The flight considered lasts:
/// planning.max_flight_time_s, else what the battery allows (derived_horizon_s) when that is
/// finite, else only the departure is checked.
void check_atlas_time(const planning::MissionScenario& s, const CityEnvironment& city) {
  if (s.fixed_sun_enu || !s.departure_given) return;
  double horizon = s.request.limits.max_flight_time_s;
  if (!(horizon > 0)) horizon = planning::derived_horizon_s(s.request.vehicle);
  if (!std::isfinite(horizon)) horizon = 0;  // no bound known: the departure only
  const auto problem = atlas_time_problem(city, s.request.departure, horizon);
  if (!problem) return;
  throw InputError(s.file + ": mission.departure: " + *problem +
                   " (planning.max_flight_time_s, else the battery's horizon); depart inside "
                   "it, shorten planning.max_flight_time_s, or build the atlas for the "
                   "flight's hours");
}

/// A scenario on a tiled city: the CityEnvironment, seen from the frame of the start's tile
/// (CityMissionEnvironment), restricted to the box of start and goal grown by city.margin_m.
planning::ScenarioWorld load_city_world(const planning::MissionScenario& s) {
  const planning::CitySource& c = *s.city;
  if (!fs::exists(c.city / mapping::kCityManifestFile))
    throw InputError(s.file + ": field 'city.city': no city at " + c.city.string() + " (no " +
                     mapping::kCityManifestFile + "; create it with `helio import SOURCES " +
                     "--tile-size N --out " + c.city.string() + "`)");
  CityEnvironmentOptions o;
  // A dense lattice is filled layer by layer over the whole box: with fewer open tiles than
  // the box meets, every layer reopens them all.
  o.max_open_tiles = kCityPlanOpenTiles;
  o.shadow_mode = c.shadow_mode;
  if (s.departure_given) o.use.departure = s.request.departure;
  o.use.fixed_sun_enu = s.fixed_sun_enu;
  o.use.solar = s.solar;
  std::shared_ptr<const CityEnvironment> city;
  try {
    city = std::make_shared<const CityEnvironment>(c.city, c.atlas, o);
  } catch (const Error& e) {
    throw InputError(s.file + ": field 'city': " + e.what());
  }
  check_atlas_time(s, *city);
  const Eigen::Vector3d start = city_point(s.start, *city, s.file + ": mission.start");
  const Eigen::Vector3d goal = city_point(s.goal, *city, s.file + ": mission.goal");
  const std::size_t frame = *city->tile_at(start.x(), start.y());
  auto env = std::make_shared<const CityMissionEnvironment>(city, frame);
  if (c.margin_m) {
    constexpr double kInf = std::numeric_limits<double>::infinity();
    Eigen::AlignedBox3d b;
    b.extend(env->from_crs(start));
    b.extend(env->from_crs(goal));
    b.min() -= Eigen::Vector3d(*c.margin_m, *c.margin_m, 0);
    b.max() += Eigen::Vector3d(*c.margin_m, *c.margin_m, 0);
    b.min().z() = -kInf;
    b.max().z() = kInf;
    env = env->with_box(b);
  }
  planning::ScenarioWorld w;
  w.env = env;
  w.origin = env->origin();
  w.crs = city->manifest().crs;
  w.note = "city " + c.city.string() + " (" + std::to_string(city->manifest().tiles.size()) +
           " tiles, " + w.crs + "), planned in the frame of tile " +
           city->manifest().tiles[frame].id;
  if (!c.atlas.empty()) w.note += " with atlas " + c.atlas.string();
  return w;
}

}  // namespace

planning::ScenarioWorld plot_world(const planning::ScenarioWorld& world,
                                   const std::vector<planning::PlanResult>& results,
                                   double margin_m) {
  const auto* city = dynamic_cast<const CityMissionEnvironment*>(world.env.get());
  if (!city) return world;
  Eigen::AlignedBox3d b;
  for (const auto& r : results)
    for (const auto& wp : r.path) b.extend(wp.position);
  if (b.isEmpty()) return world;
  b.min() -= Eigen::Vector3d(margin_m, margin_m, 0);
  b.max() += Eigen::Vector3d(margin_m, margin_m, 0);
  b.min().z() = -std::numeric_limits<double>::infinity();
  b.max().z() = std::numeric_limits<double>::infinity();
  planning::ScenarioWorld w = world;
  w.env = city->with_box(b);
  return w;
}

planning::ScenarioWorld load_world(const planning::MissionScenario& s) {
  if (s.prisms) return planning::prism_world(*s.prisms);
  if (!s.city->city.empty()) return load_city_world(s);
  const planning::CitySource& c = *s.city;
  // The scenario's own messages name the file and the field.
  const bool has_bundle = !c.bundle.empty() && fs::exists(c.bundle / "metadata.json");
  if (!has_bundle && c.import_file.empty())
    throw InputError(s.file + ": field 'city.bundle': no bundle at " + c.bundle.string() +
                     " (create it with `helio import ... --out " + c.bundle.string() +
                     "`, or give 'city.import')");
  if (!has_bundle && !fs::exists(c.import_file))
    throw InputError(s.file + ": field 'city.import': file " + c.import_file.string() +
                     " does not exist");
  WorldSource source;
  source.bundle = c.bundle;
  source.import_file = c.import_file;
  source.import_resolution_m = c.import_resolution_m;
  source.atlas = c.atlas;
  source.shadow_mode = c.shadow_mode;
  WorldUse use;
  if (s.departure_given) use.departure = s.request.departure;
  use.fixed_sun_enu = s.fixed_sun_enu;
  use.solar = s.solar;
  use.altitude_band = AltitudeBand{s.request.vehicle.z_min_m, s.request.vehicle.z_max_m};
  World opened = open_world(source, use);
  planning::ScenarioWorld w;
  w.env = opened.env;
  w.bundle = opened.bundle;
  w.origin = opened.bundle->metadata.origin;
  w.note = opened.note;
  return w;
}

}  // namespace helio::app
