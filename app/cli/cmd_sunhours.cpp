// helio sunhours BUNDLE --date YYYY-MM-DD --height M --out FILE.png: hours of direct sun per
// cell at one height above the ground over a day, from the atlas rasteriser (one cell layer).
#include "command_registry.hpp"

#include "helio/app/plot.hpp"

#include "helio/mapping/bundle.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/mapping/files.hpp"
#include "helio/shadow/atlas.hpp"
#include "helio/shadow/sun.hpp"
#include "helio/shadow/time.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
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
               const std::vector<double>& hours, double max_hours, const mapping::CityMesh& mesh,
               const std::string& title) {
  constexpr int kHourBins = 8;
  constexpr double kFigureWidthPx = 1600, kMapHeightPx = 1100;
  auto bin_of = [&](double h) {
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
      rings[bin].push_back({{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}});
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
  app::plot::draw_roofs(p, mesh);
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
/// the horizon at the bundle origin; each sample stands for `step` seconds.
std::vector<shadow::AtlasSlot> daylight_samples(const mapping::BundleMetadata& meta, double day0,
                                                double step) {
  std::vector<shadow::AtlasSlot> slots;
  for (double t = day0 + step / 2; t < day0 + 86400; t += step) {
    const auto sun = shadow::sun_position(meta.origin.lat_deg, meta.origin.lon_deg, meta.origin.h_m,
                                          shadow::UtcTime{t});
    if (sun.above_horizon()) slots.push_back({shadow::UtcTime{t}, sun.direction_enu});
  }
  return slots;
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

const RegisterCommand kSunhours([](CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "sunhours", "Hours of direct sun per cell at a height above the ground over one day");
  struct Args {
    std::string bundle, date, out, csv, step = "15m";
    double height = 1.5, resolution = 1.0;
  };
  auto args = std::make_shared<Args>();
  cmd->add_option("bundle", args->bundle, "City bundle directory (from helio import)")->required();
  cmd->add_option("--date", args->date,
                  "Day YYYY-MM-DD, as local mean solar time 00:00..24:00 at the bundle origin")
      ->required();
  cmd->add_option("--height", args->height, "Height above the ground, metres")->required();
  cmd->add_option("--out", args->out, "PNG map to write")->required();
  cmd->add_option("--csv", args->csv, "Also write x,y,hours per cell (local metres) to this CSV");
  cmd->add_option("--step", args->step, "Time step; each sample stands for one step")
      ->capture_default_str();
  cmd->add_option("--resolution", args->resolution, "Cell edge, metres")->capture_default_str();
  return [args]() {
    const double step = shadow::parse_duration_s(args->step);
    if (!(args->height >= 0) || !std::isfinite(args->height)) {
      throw RangeError("--height must be a non-negative number of metres");
    }
    const mapping::CityBundle bundle = mapping::load_bundle(args->bundle);
    const auto& meta = bundle.metadata;
    // The day at the origin's longitude: local mean time 00:00 is 00:00Z - lon/15 hours.
    const double day0 = parse_date(args->date).unix_s - meta.origin.lon_deg / 15.0 * 3600.0;
    const std::vector<shadow::AtlasSlot> slots = daylight_samples(meta, day0, step);
    // One cell layer whose centres are at `height` above the ground.
    shadow::AtlasGridOptions opt;
    opt.resolution_m = args->resolution;
    opt.z0_m = meta.bbox.min().z() + args->height - args->resolution / 2;
    opt.top_m = args->resolution;
    const shadow::AtlasGrid g = shadow::make_grid(meta.bbox, opt);
    const std::vector<double> hours = sun_hours(bundle, g, slots, step);
    const double max_hours = std::max(1.0, slots.size() * step / 3600.0);
    char title[160];
    std::snprintf(title, sizeof title, "Hours of direct sun, %s, %.1f m above ground (bundle %s)",
                  args->date.c_str(), args->height, meta.bundle_id.substr(0, 12).c_str());
    write_png(args->out, g, hours, max_hours, bundle.mesh, title);
    if (!args->csv.empty()) write_hours_csv(args->csv, g, hours);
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
