// helio atlas BUNDLE --start T --end T --step 15m --out FILE: precompute the shadow atlas.
// helio atlas CITY ... --out ATLASDIR: the atlas of a city of tiles in work units, on MPI ranks
// when started by mpirun or srun (app/city_atlas_run.hpp, docs/cluster.md).
#include "command_registry.hpp"
#include "number_list.hpp"

#include "helio/app/city_atlas_run.hpp"
#include "helio/mapping/bundle.hpp"
#include "helio/mapping/city.hpp"
#include "helio/mapping/errors.hpp"
#include "helio/shadow/atlas.hpp"
#include "helio/shadow/time.hpp"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>

namespace helio::cli {
namespace {

Eigen::AlignedBox2d parse_extent(const std::string& text) {
  const auto v = parse_number_list(text, "--extent", 4, 4);
  if (!(v[2] > v[0]) || !(v[3] > v[1])) {
    throw RangeError(
        "--extent takes xmin,ymin,xmax,ymax in local metres with xmax > xmin and "
        "ymax > ymin, got '" +
        text + "'");
  }
  return {Eigen::Vector2d(v[0], v[1]), Eigen::Vector2d(v[2], v[3])};
}

/// Progress on stderr: a bar with an ETA on a terminal, one line per 10% otherwise; `what`
/// names the things counted ("slots", "units").
class Progress {
 public:
  explicit Progress(const char* what = "slots")
      : what_(what), tty_(::isatty(STDERR_FILENO) == 1), t0_(std::chrono::steady_clock::now()) {}
  void operator()(std::size_t done, std::size_t total) {
    const double f = total ? static_cast<double>(done) / static_cast<double>(total) : 1.0;
    const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    const double eta = f > 0 ? el * (1 - f) / f : 0;
    if (tty_) {
      const int width = 30, fill = static_cast<int>(f * width);
      std::fprintf(stderr, "\r[%s%s] %3.0f%%  %zu/%zu %s  ETA %5.1f s ",
                   std::string(static_cast<std::size_t>(fill), '#').c_str(),
                   std::string(static_cast<std::size_t>(width - fill), '.').c_str(), 100 * f, done,
                   total, what_, eta);
      if (done == total) std::fprintf(stderr, "\n");
    } else {
      const int decile = static_cast<int>(f * 10 + 1e-9);
      while (last_decile_ < decile) {
        ++last_decile_;
        std::fprintf(stderr, "atlas: %d%% (%zu/%zu %s, %.1f s, ETA %.1f s)\n", last_decile_ * 10,
                     done, total, what_, el, eta);
      }
    }
    std::fflush(stderr);
  }

 private:
  const char* what_;
  bool tty_;
  std::chrono::steady_clock::time_point t0_;
  int last_decile_ = 0;
};

struct AtlasArgs {
  std::string bundle, start, end, step = "15m", extent, out;
  double resolution = 1.0, top = -1;
  std::size_t slots_per_unit = app::kDefaultSlotsPerUnit;
  double halo_cap = shadow::TileAtlasOptions{}.halo_cap_m;
};

/// `helio atlas CITY`: the units of the city's atlas on this process or on the MPI ranks.
int run_city_atlas_command(const AtlasArgs& args) {
  if (!args.extent.empty() || args.top != -1) {
    throw RangeError(
        "atlas: --extent and --top are for a single bundle; a city's tiles each cover their "
        "square, up to the highest building in reach + 10 m");
  }
  const auto t0 = std::chrono::steady_clock::now();
  app::CityAtlasRequest request;
  request.city_dir = args.bundle;
  request.out_dir = args.out;
  request.start = shadow::parse_iso8601(args.start);
  request.end = shadow::parse_iso8601(args.end);
  request.step_s = shadow::parse_duration_s(args.step);
  request.slots_per_unit = args.slots_per_unit;
  request.tile.resolution_m = args.resolution;
  request.tile.halo_cap_m = args.halo_cap;
  Progress progress("units");
  const app::CityAtlasRunResult r =
      app::run_city_atlas(request, [&](std::size_t d, std::size_t n) { progress(d, n); });
  if (!r.is_root) return 0;
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const auto& m = r.manifest;
  std::uint64_t bytes = 0;
  for (const auto& u : m.units) bytes += u.bytes;
  std::cout << "city atlas " << args.out << " of " << args.bundle << "\n"
            << "  slots       " << m.slot_times.size() << " ("
            << shadow::format_iso8601(m.slot_times.front()) << " .. "
            << shadow::format_iso8601(m.slot_times.back()) << ")\n"
            << "  units       " << m.units.size() << " (computed " << r.computed << ", skipped "
            << r.skipped << ")\n"
            << "  bytes       " << bytes << "\n"
            << "  ranks       " << r.ranks << "\n"
            << "  time        " << s << " s\n";
  return 0;
}

const RegisterCommand kAtlas([](CLI::App& app) {
  auto* cmd = app.add_subcommand("atlas", "Precompute the shadow atlas of a city bundle or a city");
  auto args = std::make_shared<AtlasArgs>();
  cmd->add_option("bundle", args->bundle,
                  "City bundle directory, or a city of tiles (helio import --tile-size)")
      ->required();
  cmd->add_option("--start", args->start,
                  "First slot, ISO 8601 with offset, e.g. 2024-06-21T00:00Z")
      ->required();
  cmd->add_option("--end", args->end, "Last slot at or before this time, ISO 8601 with offset")
      ->required();
  cmd->add_option("--step", args->step, "Slot spacing, e.g. 15m, 900s, 1h")->capture_default_str();
  cmd->add_option("--resolution", args->resolution, "Cell edge, metres")->capture_default_str();
  cmd->add_option("--top", args->top,
                  "Height of the volume above the ground, metres (default: highest building + 10)");
  cmd->add_option("--extent", args->extent,
                  "xmin,ymin,xmax,ymax in local metres (default: the bundle's bounding box)");
  cmd->add_option("--slots-per-unit", args->slots_per_unit,
                  "A city: consecutive slots of one tile per work unit")
      ->capture_default_str();
  cmd->add_option("--halo-cap", args->halo_cap,
                  "A city: farthest a shadow is followed into another tile, metres")
      ->capture_default_str();
  cmd->add_option("--out", args->out,
                  "Atlas file to write (written atomically); for a city, the atlas directory")
      ->required();
  return [args]() {
    if (mapping::is_city(args->bundle)) return run_city_atlas_command(*args);
    const auto t0 = std::chrono::steady_clock::now();
    const shadow::UtcTime start = shadow::parse_iso8601(args->start);
    const shadow::UtcTime end = shadow::parse_iso8601(args->end);
    const double step = shadow::parse_duration_s(args->step);
    const mapping::CityBundle bundle = mapping::load_bundle(args->bundle);
    const auto& meta = bundle.metadata;
    shadow::AtlasGridOptions opt;
    opt.resolution_m = args->resolution;
    if (args->top > 0)
      opt.top_m = args->top;
    else if (args->top != -1)
      throw RangeError("--top must be a positive height in metres");
    if (!args->extent.empty()) opt.extent = parse_extent(args->extent);
    const auto slots = shadow::daylight_slots(meta.origin, start, end, step);
    if (slots.empty()) {
      throw RangeError("atlas: the sun is below the horizon at every slot from " + args->start +
                       " to " + args->end + "; nothing to compute");
    }
    Progress progress;
    const shadow::AtlasData data =
        shadow::build_atlas(bundle.mesh, meta.bundle_id, meta.origin, meta.bbox, slots, opt, step,
                            [&](std::size_t d, std::size_t n) { progress(d, n); });
    shadow::write_atlas(data, args->out);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const auto& g = data.grid;
    std::uint64_t ranges = 0;
    for (const auto& sh : data.shadows) ranges += sh.ranges.size();
    std::cout << "atlas " << args->out << " for bundle " << meta.bundle_id << "\n"
              << "  slots       " << slots.size() << " ("
              << shadow::format_iso8601(slots.front().time) << " .. "
              << shadow::format_iso8601(slots.back().time) << ")\n"
              << "  grid        " << g.nx << " x " << g.ny << " x " << g.nz << " cells of "
              << g.resolution_m << " m\n"
              << "  ranges      " << ranges << "\n"
              << "  time        " << s << " s\n";
    return 0;
  };
});

}  // namespace
}  // namespace helio::cli
