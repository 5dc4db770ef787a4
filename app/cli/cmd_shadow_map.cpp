// helio shadow-map BUNDLE|CITY --time T --height M [--atlas A] --out FILE.tif [--csv F]: where
// the sun shines at one instant and one height above the ground, as a Byte GeoTIFF on a
// north-up grid of the CRS (1 sunlit, 0 shade, 255 nodata: inside buildings or outside the
// map). Every cell is the answer `helio query ... sunlit` gives at the cell's centre: the same
// environment (LocalEnvironment of a bundle, CityEnvironment of a city) asked in one batch.
#include "command_registry.hpp"

#include "helio/app/city_environment.hpp"
#include "helio/app/gis.hpp"
#include "helio/app/world.hpp"
#include "helio/mapping/bundle.hpp"
#include "helio/mapping/city.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/mapping/files.hpp"
#include "helio/shadow/atlas.hpp"
#include "helio/shadow/city_atlas.hpp"
#include "helio/shadow/time.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>

namespace helio::cli {
namespace {

struct ShadowMapArgs {
  std::string world, time, atlas, out, csv;
  double height = 1.5, resolution = 1.0;
};

/// Refuses a time more than half a step from the atlas's slots (the atlas's time rule): the
/// user asked for the atlas, so an answer from elsewhere would not be what was asked.
void check_atlas_time(shadow::UtcTime t, shadow::UtcTime first, shadow::UtcTime last, double step_s,
                      const std::string& atlas) {
  if (t.unix_s < first.unix_s - step_s / 2 || t.unix_s > last.unix_s + step_s / 2) {
    throw RangeError("--time " + shadow::format_iso8601(t) + " is outside the atlas " + atlas +
                     " (slots " + shadow::format_iso8601(first) + " .. " +
                     shadow::format_iso8601(last) + ", step " + std::to_string(step_s) + " s)");
  }
}

/// The cells' sample points, which have data, and the answers, cell by cell.
struct Samples {
  std::vector<Eigen::Vector3d> points;  ///< Where the environment is asked (its frame).
  std::vector<Eigen::Vector3d> crs;     ///< Easting, northing, height of the cell centre.
  std::vector<bool> inside;             ///< In the map's extent.
};

std::vector<std::uint8_t> classify(const shadow::Environment& env, const Samples& s,
                                   shadow::UtcTime t) {
  std::vector<Eigen::Vector3d> asked;
  std::vector<std::size_t> where;
  for (std::size_t i = 0; i < s.points.size(); ++i)
    if (s.inside[i]) asked.push_back(s.points[i]), where.push_back(i);
  const auto occupancy = env.occupancy_batch(asked);
  const auto lit = env.sunlit_batch(asked, t);
  std::vector<std::uint8_t> band(s.points.size(), app::kByteNodata);
  for (std::size_t k = 0; k < asked.size(); ++k)
    if (occupancy[k] == shadow::Occupancy::free) band[where[k]] = lit[k] ? 1 : 0;
  return band;
}

/// CSV of the cells with data: easting, northing, height (CRS), the point asked (a bundle's
/// local metres; a city: the same CRS point), sunlit 0/1. Written atomically.
void write_csv(const std::string& file, const Samples& s, const std::vector<std::uint8_t>& band) {
  write_file_atomically(file, [&](const std::filesystem::path& tmp) {
    std::ofstream out(tmp);
    if (!out) throw InputError(file + ": cannot create");
    out << "easting_m,northing_m,height_m,x_m,y_m,z_m,sunlit\n";
    char line[200];
    for (std::size_t i = 0; i < band.size(); ++i) {
      if (band[i] == app::kByteNodata) continue;
      const auto& c = s.crs[i];
      const auto& p = s.points[i];
      std::snprintf(line, sizeof line, "%.3f,%.3f,%.3f,%.6f,%.6f,%.6f,%d\n", c.x(), c.y(), c.z(),
                    p.x(), p.y(), p.z(), int(band[i]));
      out << line;
    }
    out.flush();
    if (!out) throw InputError(file + ": write failed");
  });
}

void report(const ShadowMapArgs& a, const app::CrsRaster& r, const std::vector<std::uint8_t>& b) {
  std::size_t lit = 0, shade = 0;
  for (auto v : b) lit += v == 1, shade += v == 0;
  std::cout << "shadow-map " << a.out << ": " << r.cols << " x " << r.rows << " cells of "
            << r.resolution_m << " m in " << r.crs << " at " << a.height << " m, " << lit
            << " sunlit, " << shade << " shade, " << b.size() - lit - shade << " nodata\n";
}

int shadow_map_bundle(const ShadowMapArgs& a, shadow::UtcTime t) {
  const auto meta = mapping::load_bundle_metadata(a.world);
  const app::CrsFrame frame(meta.crs, meta.origin);  // no usable CRS: fail before the work
  if (!a.atlas.empty()) {
    const auto atlas = shadow::Atlas::open(a.atlas, meta.bundle_id);
    if (atlas.slot_count() == 0) throw InputError(a.atlas + ": the atlas has no slots");
    check_atlas_time(t, atlas.slot(0).time, atlas.slot(atlas.slot_count() - 1).time, atlas.step_s(),
                     a.atlas);
  }
  app::WorldSource source;
  source.bundle = a.world;
  source.atlas = a.atlas;
  const app::World world = app::open_world(source);
  // The local grid of `helio sunhours` (the box rounded outwards to whole cells from its
  // south-west corner), so both rasters of a bundle share one CRS grid.
  const Eigen::Vector2d lo = meta.bbox.min().head<2>(), span = meta.bbox.max().head<2>() - lo;
  const Eigen::Vector2d cells = (span.array() / a.resolution - 1e-9).ceil().max(1.0).matrix();
  const Eigen::AlignedBox2d extent(lo, lo + cells * a.resolution);
  const double z = meta.bbox.min().z() + a.height;
  const app::CrsRaster r = app::crs_raster_over(frame, meta.crs, extent, z, a.resolution);
  Samples s;
  for (std::uint32_t row = 0; row < r.rows; ++row)
    for (std::uint32_t col = 0; col < r.cols; ++col) {
      const Eigen::Vector2d e = r.centre(col, row);
      const Eigen::Vector3d c(e.x(), e.y(), meta.origin.h_m + z);
      const Eigen::Vector3d p = frame.to_local(c);
      s.crs.push_back(c);
      s.points.emplace_back(p.x(), p.y(), z);  // on the layer, as the atlas and sunhours take it
      s.inside.push_back(extent.contains(p.head<2>()));
    }
  const auto band = classify(*world.env, s, t);
  app::write_geotiff_byte(a.out, r, band, "sunlit (1) or shade (0) at " + a.time);
  if (!a.csv.empty()) write_csv(a.csv, s, band);
  report(a, r, band);
  return 0;
}

int shadow_map_city(const ShadowMapArgs& a, shadow::UtcTime t) {
  const mapping::CityManifest city = mapping::load_city_manifest(a.world);
  if (city.tiles.empty()) throw InputError(a.world + ": the city has no tiles");
  const app::CrsFrame probe(city.crs, city.tiles.front().origin);  // projected CRS?
  if (!a.atlas.empty()) {
    const auto atlas = shadow::load_city_atlas_manifest(a.atlas);
    if (atlas.slot_times.empty()) throw InputError(a.atlas + ": the atlas has no slots");
    check_atlas_time(t, atlas.slot_times.front(), atlas.slot_times.back(), atlas.step_s, a.atlas);
  }
  const app::CityEnvironment env(a.world, a.atlas);
  Eigen::AlignedBox2d all;
  double ground = INFINITY;
  for (const auto& tile : city.tiles)
    all.extend(tile.bounds), ground = std::min(ground, tile.origin.h_m);
  const double h = ground + a.height;  // the tiles' origins are at the city's ground
  app::CrsRaster r;
  r.crs = city.crs;
  r.resolution_m = a.resolution;
  r.x_min_m = std::floor(all.min().x() / a.resolution) * a.resolution;
  r.y_max_m = std::ceil(all.max().y() / a.resolution) * a.resolution;
  r.cols = std::uint32_t(std::ceil((all.max().x() - r.x_min_m) / a.resolution - 1e-9));
  r.rows = std::uint32_t(std::ceil((r.y_max_m - all.min().y()) / a.resolution - 1e-9));
  Samples s;
  for (std::uint32_t row = 0; row < r.rows; ++row)
    for (std::uint32_t col = 0; col < r.cols; ++col) {
      const Eigen::Vector2d e = r.centre(col, row);
      s.crs.emplace_back(e.x(), e.y(), h);
      s.points.push_back(s.crs.back());
      s.inside.push_back(env.tile_at(e.x(), e.y()).has_value());
    }
  const auto band = classify(env, s, t);
  app::write_geotiff_byte(a.out, r, band, "sunlit (1) or shade (0) at " + a.time);
  if (!a.csv.empty()) write_csv(a.csv, s, band);
  report(a, r, band);
  return 0;
}

const RegisterCommand kShadowMap([](CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "shadow-map",
      "Sunlit (1) or shade (0) per cell at one instant and height, as a GeoTIFF in the CRS");
  auto a = std::make_shared<ShadowMapArgs>();
  cmd->add_option("bundle", a->world, "City bundle or city directory (from helio import)")
      ->required();
  cmd->add_option("--time", a->time, "Instant, ISO 8601 with an offset")->required();
  cmd->add_option("--height", a->height, "Height above the ground, metres")->required();
  cmd->add_option("--atlas", a->atlas, "Shadow atlas of the bundle, or a city's ATLASDIR");
  cmd->add_option("--out", a->out, "GeoTIFF to write (.tif)")->required();
  cmd->add_option("--csv", a->csv, "Also write every cell with data to this CSV");
  cmd->add_option("--resolution", a->resolution, "Cell edge, metres")->capture_default_str();
  return [a]() {
    if (!(a->height >= 0) || !std::isfinite(a->height)) {
      throw RangeError("--height must be a non-negative number of metres");
    }
    if (!(a->resolution > 0) || !std::isfinite(a->resolution)) {
      throw RangeError("--resolution must be a positive number of metres");
    }
    app::check_geotiff_path(a->out);
    const shadow::UtcTime t = shadow::parse_iso8601(a->time);
    return mapping::is_city(a->world) ? shadow_map_city(*a, t) : shadow_map_bundle(*a, t);
  };
});

}  // namespace
}  // namespace helio::cli
