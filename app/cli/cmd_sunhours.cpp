// helio sunhours BUNDLE|CITY --date YYYY-MM-DD --height M --out FILE.png: hours of direct sun per
// cell at one height above the ground over a day, from the atlas rasteriser (one cell layer).
// A city: per tile, the same over the tile's square in the tile's frame with the per-slot halo
// (shadow::gather_halo_mesh), sampled at the centres of a CRS raster of the whole city.
#include "command_registry.hpp"

#include "helio/app/gis.hpp"
#include "helio/app/plot.hpp"

#include "helio/mapping/bundle.hpp"
#include "helio/mapping/city.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/mapping/files.hpp"
#include "helio/mapping/georeference.hpp"
#include "helio/shadow/atlas.hpp"
#include "helio/shadow/city_atlas.hpp"
#include "helio/shadow/sun.hpp"
#include "helio/shadow/time.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <memory>
#include <optional>
#include <string>

namespace helio::cli {
namespace {

/// Viridis, 9 stops (matplotlib's table sampled at k/8): perceptually uniform, colour-blind safe.
std::array<double, 3> viridis(double t) {
  static const double stops[9][3] = {
      {0.267, 0.005, 0.329}, {0.279, 0.175, 0.483}, {0.230, 0.322, 0.546},
      {0.173, 0.449, 0.558}, {0.128, 0.567, 0.551}, {0.158, 0.684, 0.502},
      {0.369, 0.789, 0.383}, {0.678, 0.864, 0.190}, {0.993, 0.906, 0.144}};
  t = std::clamp(t, 0.0, 1.0) * 8;
  const int i = std::min(7, static_cast<int>(t));
  const double f = t - i;
  return {stops[i][0] + f * (stops[i + 1][0] - stops[i][0]),
          stops[i][1] + f * (stops[i + 1][1] - stops[i][1]),
          stops[i][2] + f * (stops[i + 1][2] - stops[i][2])};
}

/// Map of hours (plot module, PNG surface): north up at one scale, cells binned into
/// kHourBins colours of viridis with one legend entry per bin, roofs drawn over them.
void write_png(const std::filesystem::path& file, const shadow::AtlasGrid& g,
               const std::vector<double>& hours, double max_hours, const mapping::CityMesh* mesh,
               const std::string& title) {
  constexpr int kHourBins = 8;
  constexpr double kFigureWidthPx = 1600, kMapHeightPx = 1100;
  auto bin_of = [&](double h) {  // -1: no value (a city's raster outside every tile)
    if (std::isnan(h)) return -1;
    return std::clamp(int(h / max_hours * kHourBins), 0, kHourBins - 1);
  };
  // One ring per run of same-bin cells along a row, so the map is a few shapes, not millions.
  std::vector<std::vector<std::vector<Eigen::Vector2d>>> rings(kHourBins);
  for (std::uint32_t iy = 0; iy < g.ny; ++iy) {
    const double y0 = g.y_min_m + iy * g.resolution_m, y1 = y0 + g.resolution_m;
    for (std::uint32_t ix = 0; ix < g.nx;) {
      const int bin = bin_of(hours[std::size_t{iy} * g.nx + ix]);
      std::uint32_t end = ix + 1;
      while (end < g.nx && bin_of(hours[std::size_t{iy} * g.nx + end]) == bin) ++end;
      const double x0 = g.x_min_m + ix * g.resolution_m, x1 = g.x_min_m + end * g.resolution_m;
      if (bin >= 0) rings[bin].push_back({{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}});
      ix = end;
    }
  }
  app::plot::Figure fig(title, kFigureWidthPx);
  auto& p =
      app::plot::map_panel(fig, {g.x_min_m, g.x_max_m(), g.y_min_m, g.y_max_m()}, kMapHeightPx);
  for (int b = kHourBins - 1; b >= 0; --b) {
    const auto c = viridis((b + 0.5) / kHourBins);
    char label[64];
    std::snprintf(label, sizeof label, "%.1f - %.1f h of direct sun", max_hours * b / kHourBins,
                  max_hours * (b + 1) / kHourBins);
    p.polygons(std::move(rings[std::size_t(b)]), {c[0], c[1], c[2]}, 1.0, std::nullopt, label);
  }
  if (mesh) app::plot::draw_roofs(p, *mesh);
  fig.write_png(file);
}

/// Parses YYYY-MM-DD (a calendar date) into the UTC instant of its 00:00Z.
shadow::UtcTime parse_date(const std::string& text) {
  if (text.size() != 10 || text[4] != '-' || text[7] != '-') {
    throw RangeError("--date '" + text + "': expected YYYY-MM-DD");
  }
  return shadow::parse_iso8601(text + "T00:00:00Z");
}

/// The sun's direction at the middle of every `step` of the day from `day0` while it is above
/// the horizon at `origin`; each sample stands for `step` seconds. The day is the local mean
/// solar day at the origin's longitude: 00:00 local mean time is 00:00Z - lon/15 hours.
/// Throws RangeError when the sun never rises (polar night).
std::vector<shadow::AtlasSlot> daylight_samples(const mapping::GeoPoint& origin,
                                                const std::string& date, double step) {
  const double day0 = parse_date(date).unix_s - origin.lon_deg / 15.0 * 3600.0;
  std::vector<shadow::AtlasSlot> slots;
  for (double t = day0 + step / 2; t < day0 + 86400; t += step) {
    const auto sun =
        shadow::sun_position(origin.lat_deg, origin.lon_deg, origin.h_m, shadow::UtcTime{t});
    if (sun.above_horizon()) slots.push_back({shadow::UtcTime{t}, sun.direction_enu});
  }
  if (slots.empty()) {
    throw RangeError("--date " + date + ": the sun does not rise at lat " +
                     std::to_string(origin.lat_deg) + ", lon " + std::to_string(origin.lon_deg));
  }
  return slots;
}

/// One cell layer over `extent` (local metres) whose centres are `height` above `ground_z`.
shadow::AtlasGrid layer_grid(const Eigen::AlignedBox3d& bbox,
                             const std::optional<Eigen::AlignedBox2d>& extent, double ground_z,
                             double height, double resolution) {
  shadow::AtlasGridOptions opt;
  opt.extent = extent;
  opt.resolution_m = resolution;
  opt.z0_m = ground_z + height - resolution / 2;
  opt.top_m = resolution;
  return shadow::make_grid(bbox, opt);
}

/// Hours of direct sun of every column of the one-layer grid `g` over the samples.
std::vector<double> sun_hours(const mapping::CityBundle& bundle, const shadow::AtlasGrid& g,
                              const std::vector<shadow::AtlasSlot>& slots, double step) {
  const shadow::ShadowRasterizer raster(bundle.mesh, g);
  std::vector<double> hours(g.columns(), 0.0);
  for (const auto& s : slots) {
    const shadow::SlotShadow shade = raster.compute(s.sun_enu);
    for (std::size_t c = 0; c < g.columns(); ++c) {
      if (shade.offsets[c] == shade.offsets[c + 1]) hours[c] += step / 3600.0;
    }
  }
  return hours;
}

/// A city's tile: hours of direct sun of every column of a one-layer grid over the tile's
/// square in the tile's frame, each slot rasterising the tile's mesh and its halo for that sun.
struct TileHours {
  shadow::AtlasGrid grid;
  std::vector<double> hours;
  std::size_t slots = 0;
};

TileHours tile_sun_hours(const std::filesystem::path& city_dir, const mapping::CityManifest& city,
                         const mapping::CityTile& tile, const std::string& date, double step,
                         double height, double resolution) {
  const std::vector<shadow::AtlasSlot> slots = daylight_samples(tile.origin, date, step);
  // The CRS square in the tile's frame (turned by the meridian convergence), whole cells.
  const mapping::Georeference to_frame(city.crs, tile.origin);
  Eigen::AlignedBox2d square;
  for (const auto corner : {Eigen::AlignedBox2d::BottomLeft, Eigen::AlignedBox2d::BottomRight,
                            Eigen::AlignedBox2d::TopLeft, Eigen::AlignedBox2d::TopRight}) {
    const Eigen::Vector2d c = tile.bounds.corner(corner);
    square.extend(to_frame.to_local(Eigen::Vector3d(c.x(), c.y(), tile.origin.h_m)).head<2>());
  }
  const Eigen::AlignedBox2d cells((square.min().array() / resolution).floor() * resolution,
                                  (square.max().array() / resolution).ceil() * resolution);
  // Every tile's frame origin is at the city's lowest vertex height (docs/city.md): z = 0 is
  // the ground, as the city's atlas takes it.
  const auto meta = mapping::load_bundle_metadata(city_dir / tile.file);
  const double ground_z = meta.bbox.isEmpty() ? 0.0 : std::min(0.0, meta.bbox.min().z());
  TileHours out;
  out.grid = layer_grid(Eigen::AlignedBox3d(), cells, ground_z, height, resolution);
  out.hours.assign(out.grid.columns(), 0.0);
  out.slots = slots.size();
  const double halo_cap_m = shadow::TileAtlasOptions{}.halo_cap_m;
  for (const auto& s : slots) {
    const mapping::CityMesh mesh =
        shadow::gather_halo_mesh(city_dir, city, tile.id, s.sun_enu, halo_cap_m);
    const shadow::SlotShadow shade = shadow::ShadowRasterizer(mesh, out.grid).compute(s.sun_enu);
    for (std::size_t c = 0; c < out.grid.columns(); ++c) {
      if (shade.offsets[c] == shade.offsets[c + 1]) out.hours[c] += step / 3600.0;
    }
  }
  return out;
}

/// The city's raster: cells of `resolution` in the CRS over the union of the tiles' squares.
/// hours is NaN outside every tile; `where` holds, per cell with a value, the tile index and
/// the tile-frame centre of the tile cell the value was taken from.
struct CityHours {
  shadow::AtlasGrid grid;  ///< x = easting, y = northing, CRS metres; nz = 1.
  std::vector<double> hours;
  std::vector<std::pair<std::size_t, Eigen::Vector2d>> where;
  std::size_t max_slots = 0;
};

CityHours city_sun_hours(const std::filesystem::path& city_dir, const mapping::CityManifest& city,
                         const std::string& date, double step, double height, double resolution) {
  Eigen::AlignedBox2d all;
  for (const auto& t : city.tiles) all.extend(t.bounds);
  CityHours out;
  out.grid = layer_grid(Eigen::AlignedBox3d(), all, 0.0, height, resolution);
  out.hours.assign(out.grid.columns(), std::numeric_limits<double>::quiet_NaN());
  out.where.resize(out.grid.columns());
  const auto& g = out.grid;
  for (std::size_t i = 0; i < city.tiles.size(); ++i) {  // one tile in memory at a time
    const auto& tile = city.tiles[i];
    const TileHours th = tile_sun_hours(city_dir, city, tile, date, step, height, resolution);
    out.max_slots = std::max(out.max_slots, th.slots);
    const mapping::Georeference to_frame(city.crs, tile.origin);
    const auto& tg = th.grid;
    for (std::uint32_t iy = 0; iy < g.ny; ++iy)
      for (std::uint32_t ix = 0; ix < g.nx; ++ix) {
        const Eigen::Vector3d e = g.cell_centre(ix, iy, 0);
        const Eigen::Vector2d& lo = tile.bounds.min();
        const Eigen::Vector2d& hi = tile.bounds.max();  // squares are half-open
        if (e.x() < lo.x() || e.x() >= hi.x() || e.y() < lo.y() || e.y() >= hi.y()) continue;
        const Eigen::Vector3d p = to_frame.to_local({e.x(), e.y(), tile.origin.h_m});
        const auto jx = static_cast<std::int64_t>(std::floor((p.x() - tg.x_min_m) / resolution));
        const auto jy = static_cast<std::int64_t>(std::floor((p.y() - tg.y_min_m) / resolution));
        if (jx < 0 || jy < 0 || jx >= tg.nx || jy >= tg.ny) continue;  // cannot happen: cells cover
        const std::size_t c = std::size_t{iy} * g.nx + ix;
        out.hours[c] = th.hours[std::size_t(jy) * tg.nx + std::size_t(jx)];
        out.where[c] = {i, tg.cell_centre(std::uint32_t(jx), std::uint32_t(jy), 0).head<2>()};
      }
    std::cerr << "sunhours: tile " << i + 1 << "/" << city.tiles.size() << " " << tile.id << ": "
              << tg.nx << " x " << tg.ny << " cells, " << th.slots << " daylight samples\n";
  }
  return out;
}

/// easting,northing,hours per CRS cell inside a tile, then the tile and the tile-frame centre
/// of the cell the value was taken from; written atomically.
void write_city_csv(const std::filesystem::path& csv, const mapping::CityManifest& city,
                    const CityHours& h) {
  write_file_atomically(csv, [&](const std::filesystem::path& tmp) {
    std::ofstream out(tmp);
    if (!out) throw InputError(csv.string() + ": cannot create");
    out << "easting_m,northing_m,hours,tile,tile_x_m,tile_y_m\n";
    char line[160];
    for (std::uint32_t iy = 0; iy < h.grid.ny; ++iy)
      for (std::uint32_t ix = 0; ix < h.grid.nx; ++ix) {
        const std::size_t c = std::size_t{iy} * h.grid.nx + ix;
        if (std::isnan(h.hours[c])) continue;
        const auto e = h.grid.cell_centre(ix, iy, 0);
        const auto& [tile, p] = h.where[c];
        std::snprintf(line, sizeof line, "%.3f,%.3f,%.4f,%s,%.4f,%.4f\n", e.x(), e.y(), h.hours[c],
                      city.tiles[tile].id.c_str(), p.x(), p.y());
        out << line;
      }
    out.flush();
    if (!out) throw InputError(csv.string() + ": write failed");
  });
}

/// The city's raster is already a CRS grid: rows flipped to north first.
void write_city_geotiff(const std::string& file, const mapping::CityManifest& city,
                        const CityHours& h, const std::string& description) {
  const auto& g = h.grid;
  app::CrsRaster r{city.crs, g.x_min_m, g.y_max_m(), g.resolution_m, g.nx, g.ny};
  std::vector<double> band(r.cells());
  for (std::uint32_t row = 0; row < r.rows; ++row)
    for (std::uint32_t col = 0; col < r.cols; ++col)
      band[std::size_t{row} * r.cols + col] = h.hours[std::size_t{g.ny - 1 - row} * g.nx + col];
  app::write_geotiff_float(file, r, band, description);
}

/// What a GeoTIFF of the hours is called, for its band description.
std::string hours_description(const std::string& date, double height) {
  char text[160];
  std::snprintf(text, sizeof text, "hours of direct sun on %s at %.2f m above the ground",
                date.c_str(), height);
  return text;
}

int sunhours_city(const std::string& dir, const std::string& date, double step, double height,
                  double resolution, const std::string& png, const std::string& csv,
                  const std::string& geotiff) {
  const mapping::CityManifest city = mapping::load_city_manifest(dir);
  if (!geotiff.empty() && city.tiles.empty()) throw InputError(dir + ": the city has no tiles");
  if (!geotiff.empty()) app::CrsFrame(city.crs, city.tiles.front().origin);  // CRS usable?
  const CityHours h = city_sun_hours(dir, city, date, step, height, resolution);
  const double max_hours = std::max(1.0, h.max_slots * step / 3600.0);
  char title[200];
  std::snprintf(title, sizeof title,
                "Hours of direct sun, %s, %.1f m above ground (city, %zu tiles, %s)", date.c_str(),
                height, city.tiles.size(), city.crs.c_str());
  write_png(png, h.grid, h.hours, max_hours, nullptr, title);
  if (!csv.empty()) write_city_csv(csv, city, h);
  if (!geotiff.empty()) write_city_geotiff(geotiff, city, h, hours_description(date, height));
  std::size_t cells = 0;
  double mean = 0;
  for (double v : h.hours)
    if (!std::isnan(v)) mean += v, ++cells;
  std::cout << "sunhours " << png << ": city of " << city.tiles.size() << " tiles, " << cells
            << " CRS cells of " << resolution << " m at " << height << " m, mean sun "
            << (cells ? mean / double(cells) : 0.0) << " h\n";
  return 0;
}

/// x,y,hours per cell (local metres), written atomically.
void write_hours_csv(const std::filesystem::path& csv, const shadow::AtlasGrid& g,
                     const std::vector<double>& hours) {
  write_file_atomically(csv, [&](const std::filesystem::path& tmp) {
    std::ofstream out(tmp);
    if (!out) throw InputError(csv.string() + ": cannot create");
    out << "x_m,y_m,hours\n";
    char line[96];
    for (std::uint32_t iy = 0; iy < g.ny; ++iy)
      for (std::uint32_t ix = 0; ix < g.nx; ++ix) {
        const auto c = g.cell_centre(ix, iy, 0);
        std::snprintf(line, sizeof line, "%.3f,%.3f,%.4f\n", c.x(), c.y(),
                      hours[std::size_t{iy} * g.nx + ix]);
        out << line;
      }
    out.flush();
    if (!out) throw InputError(csv.string() + ": write failed");
  });
}

/// The bundle's hours on a north-up grid of its CRS over the local grid: each CRS cell takes
/// the value of the local cell holding its centre (converted with PROJ at the layer's height),
/// so a value is placed at most resolution / sqrt(2) from where it was computed (docs/gis.md);
/// NaN (nodata) where the centre falls outside the local grid.
void write_bundle_geotiff(const std::string& file, const app::CrsFrame& frame,
                          const mapping::BundleMetadata& meta, const shadow::AtlasGrid& g,
                          const std::vector<double>& hours, const std::string& description) {
  const double z = g.cell_centre(0, 0, 0).z();
  const app::CrsRaster r =
      app::crs_raster_over(frame, meta.crs,
                           Eigen::AlignedBox2d(Eigen::Vector2d(g.x_min_m, g.y_min_m),
                                               Eigen::Vector2d(g.x_max_m(), g.y_max_m())),
                           z, g.resolution_m);
  std::vector<double> band(r.cells(), std::numeric_limits<double>::quiet_NaN());
  for (std::uint32_t row = 0; row < r.rows; ++row)
    for (std::uint32_t col = 0; col < r.cols; ++col) {
      const Eigen::Vector2d e = r.centre(col, row);
      const Eigen::Vector3d p = frame.to_local({e.x(), e.y(), meta.origin.h_m + z});
      const double fx = std::floor((p.x() - g.x_min_m) / g.resolution_m);
      const double fy = std::floor((p.y() - g.y_min_m) / g.resolution_m);
      if (fx < 0 || fy < 0 || fx >= g.nx || fy >= g.ny) continue;
      band[std::size_t{row} * r.cols + col] = hours[std::size_t(fy) * g.nx + std::size_t(fx)];
    }
  app::write_geotiff_float(file, r, band, description);
}

const RegisterCommand kSunhours([](CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "sunhours", "Hours of direct sun per cell at a height above the ground over one day");
  struct Args {
    std::string bundle, date, out, csv, geotiff, step = "15m";
    double height = 1.5, resolution = 1.0;
  };
  auto args = std::make_shared<Args>();
  cmd->add_option("bundle", args->bundle, "City bundle or city directory (from helio import)")
      ->required();
  cmd->add_option(
         "--date", args->date,
         "Day YYYY-MM-DD, as local mean solar time 00:00..24:00 at the bundle (tile) origin")
      ->required();
  cmd->add_option("--height", args->height, "Height above the ground, metres")->required();
  cmd->add_option("--out", args->out, "PNG map to write")->required();
  cmd->add_option(
      "--csv", args->csv,
      "Also write x,y,hours per cell (local metres; a city: easting,northing) to this CSV");
  cmd->add_option("--geotiff", args->geotiff,
                  "Also write the hours as a Float32 GeoTIFF on a north-up grid of the CRS "
                  "(nodata -9999; docs/gis.md)");
  cmd->add_option("--step", args->step, "Time step; each sample stands for one step")
      ->capture_default_str();
  cmd->add_option("--resolution", args->resolution, "Cell edge, metres")->capture_default_str();
  return [args]() {
    const double step = shadow::parse_duration_s(args->step);
    if (!(args->height >= 0) || !std::isfinite(args->height)) {
      throw RangeError("--height must be a non-negative number of metres");
    }
    if (!(args->resolution > 0) || !std::isfinite(args->resolution)) {
      throw RangeError("--resolution must be a positive number of metres");
    }
    if (!args->geotiff.empty()) app::check_geotiff_path(args->geotiff);
    if (mapping::is_city(args->bundle)) {
      return sunhours_city(args->bundle, args->date, step, args->height, args->resolution,
                           args->out, args->csv, args->geotiff);
    }
    const mapping::CityBundle bundle = mapping::load_bundle(args->bundle);
    const auto& meta = bundle.metadata;
    std::optional<app::CrsFrame> frame;  // before the work: a bundle without a CRS fails here
    if (!args->geotiff.empty()) frame.emplace(meta.crs, meta.origin);
    const std::vector<shadow::AtlasSlot> slots = daylight_samples(meta.origin, args->date, step);
    const shadow::AtlasGrid g =
        layer_grid(meta.bbox, std::nullopt, meta.bbox.min().z(), args->height, args->resolution);
    const std::vector<double> hours = sun_hours(bundle, g, slots, step);
    const double max_hours = std::max(1.0, slots.size() * step / 3600.0);
    char title[160];
    std::snprintf(title, sizeof title, "Hours of direct sun, %s, %.1f m above ground (bundle %s)",
                  args->date.c_str(), args->height, meta.bundle_id.substr(0, 12).c_str());
    write_png(args->out, g, hours, max_hours, &bundle.mesh, title);
    if (!args->csv.empty()) write_hours_csv(args->csv, g, hours);
    if (frame) {
      write_bundle_geotiff(args->geotiff, *frame, meta, g, hours,
                           hours_description(args->date, args->height));
    }
    double mean = 0;
    for (double hh : hours) mean += hh;
    mean /= static_cast<double>(hours.size());
    std::cout << "sunhours " << args->out << ": " << g.nx << " x " << g.ny << " cells at "
              << args->height << " m, " << slots.size() << " daylight samples of " << step
              << " s, day length " << slots.size() * step / 3600.0 << " h, mean sun " << mean
              << " h\n";
    return 0;
  };
});

}  // namespace
}  // namespace helio::cli
