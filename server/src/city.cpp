// open_city: bundle + atlas -> shadow::LocalEnvironment for the server and `helio query`.
#include "helio/server/city.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/shadow/atlas.hpp"

#include <optional>
#include <utility>

namespace helio::server {

ServedCity open_city(const std::filesystem::path& bundle_dir, const CityOptions& options) {
  ServedCity c;
  auto bundle = std::make_shared<mapping::CityBundle>(mapping::load_bundle(bundle_dir));
  if (!bundle->occupancy) throw InputError(bundle_dir.string() + ": bundle has no occupancy map");
  shadow::LocalEnvironmentOptions o;
  o.max_clearance_m = options.clearance_max_m;
  o.shadow_mode = options.shadow_mode;
  std::optional<shadow::Atlas> atlas;
  if (!options.atlas.empty()) {
    atlas.emplace(shadow::Atlas::open(options.atlas, bundle->metadata.bundle_id));
    if (atlas->slot_count() > 0) {
      // Sun positions for the atlas's day come from the cache instead of the ERFA chain.
      const double first = atlas->slot(0).time.unix_s;
      const double last = atlas->slot(atlas->slot_count() - 1).time.unix_s;
      o.sun_window_start = shadow::UtcTime{first - 3600.0};
      o.sun_window_s = last - first + 7200.0;
    }
  }
  c.bundle = bundle;
  c.env = std::make_shared<shadow::LocalEnvironment>(bundle, o, std::move(atlas));
  const auto& m = bundle->metadata;
  c.info.bundle_id = m.bundle_id;
  c.info.crs = m.crs;
  c.info.origin_lat_deg = m.origin.lat_deg;
  c.info.origin_lon_deg = m.origin.lon_deg;
  c.info.origin_h_m = m.origin.h_m;
  c.info.resolution_m = m.resolution_m;
  c.info.atlas = options.atlas.empty() ? std::string() : options.atlas.filename().string();
  return c;
}

}  // namespace helio::server
