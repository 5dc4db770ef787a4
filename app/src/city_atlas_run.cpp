// A city's atlas in work units: the plan, one unit, and the manifest (app/city_atlas_run.hpp).
// The MPI distribution of the units is in city_atlas_mpi.cpp.
#include "helio/app/city_atlas_run.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/mapping/files.hpp"

#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <numeric>

namespace helio::app {
namespace fs = std::filesystem;

namespace {

/// CPU cost of one slot of a tile's atlas: per column (every column is encoded) and per
/// triangle of the tile's mesh, seconds; the least-squares fit over 16 units of the Berlin
/// files at 1 km tiles and 1 m cells (docs/cluster.md, "Expected wall time").
constexpr double kSlotCpuPerColumnS = 23.2e-9;
constexpr double kSlotCpuPerTriangleS = 4.19e-6;

/// The tile whose square's centre is nearest the centre of the city's bounds (ties: the first
/// in the manifest): its frame's origin decides which slots are daylight.
const mapping::CityTile& centre_tile(const mapping::CityManifest& city) {
  Eigen::AlignedBox2d all;
  for (const auto& t : city.tiles) all.extend(t.bounds);
  const Eigen::Vector2d c = all.center();
  const auto it = std::min_element(city.tiles.begin(), city.tiles.end(),
                                   [&](const mapping::CityTile& a, const mapping::CityTile& b) {
                                     return (a.bounds.center() - c).squaredNorm() <
                                            (b.bounds.center() - c).squaredNorm();
                                   });
  return *it;
}

void check_request(const CityAtlasRequest& r) {
  if (r.slots_per_unit == 0) throw RangeError("city atlas: --slots-per-unit must be at least 1");
  if (!(r.tile.resolution_m > 0) || !std::isfinite(r.tile.resolution_m))
    throw RangeError("city atlas: --resolution must be a positive number of metres");
  if (!(r.tile.halo_cap_m >= 0) || !std::isfinite(r.tile.halo_cap_m))
    throw RangeError("city atlas: --halo-cap must be a non-negative number of metres");
  std::error_code ec;
  if (fs::exists(r.out_dir, ec) && !fs::is_directory(r.out_dir, ec))
    throw InputError(r.out_dir.string() +
                     ": exists and is not a directory (--out of a city atlas)");
}

/// The units of atlas.json already in the output directory, refusing one of another city.
std::vector<shadow::CityAtlasUnit> previous_units(const fs::path& out_dir,
                                                  const std::string& city_digest,
                                                  const fs::path& city_dir) {
  if (!shadow::is_city_atlas(out_dir)) return {};
  shadow::CityAtlasManifest old = shadow::load_city_atlas_manifest(out_dir);
  if (old.city_digest != city_digest) {
    throw InputError((out_dir / shadow::kCityAtlasManifestFile).string() +
                     ": an atlas of another city (city_digest " + old.city_digest + ", but " +
                     (city_dir / mapping::kCityManifestFile).string() + " has " + city_digest +
                     "); choose another --out or remove that directory");
  }
  return std::move(old.units);
}

}  // namespace

CityAtlasPlan plan_city_atlas(const CityAtlasRequest& request) {
  check_request(request);
  CityAtlasPlan plan;
  plan.request = request;
  plan.city = mapping::load_city_manifest(request.city_dir);
  if (plan.city.tiles.empty())
    throw InputError(request.city_dir.string() + ": the city has no tiles");
  auto& m = plan.manifest;
  m.city_digest = sha256_file(request.city_dir / mapping::kCityManifestFile);
  plan.previous_units = previous_units(request.out_dir, m.city_digest, request.city_dir);
  m.crs = plan.city.crs;
  m.tile_size_m = plan.city.tile_size_m;
  m.step_s = request.step_s;
  m.resolution_m = request.tile.resolution_m;
  m.halo_cap_m = request.tile.halo_cap_m;
  const auto slots = shadow::daylight_slots(centre_tile(plan.city).origin, request.start,
                                            request.end, request.step_s);
  if (slots.empty()) {
    throw RangeError("city atlas: the sun is below the horizon at every slot from " +
                     shadow::format_iso8601(request.start) + " to " +
                     shadow::format_iso8601(request.end) + "; nothing to compute");
  }
  for (const auto& s : slots) m.slot_times.push_back(s.time);
  const double side = std::ceil(plan.city.tile_size_m / request.tile.resolution_m);
  for (const auto& tile : plan.city.tiles) {
    const mapping::BundleMetadata meta =
        mapping::load_bundle_metadata(request.city_dir / tile.file);
    for (std::size_t first = 0; first < slots.size(); first += request.slots_per_unit) {
      shadow::CityAtlasUnit u;
      u.tile_id = tile.id;
      u.first_slot = first;
      u.slot_count = std::min(request.slots_per_unit, slots.size() - first);
      u.file = "tiles/" + tile.id + "/" + std::to_string(u.first_slot) + "_" +
               std::to_string(u.slot_count) + ".atlas";
      const double slot_cpu_s =
          kSlotCpuPerColumnS * side * side + kSlotCpuPerTriangleS * meta.triangles;
      const double cost = slot_cpu_s * static_cast<double>(u.slot_count);
      m.units.push_back(std::move(u));
      plan.unit_bundle_id.push_back(meta.bundle_id);
      plan.unit_cost.push_back(cost);
    }
  }
  plan.order.resize(m.units.size());
  std::iota(plan.order.begin(), plan.order.end(), std::size_t{0});
  // Largest first, so that the last units handed out are small and the ranks finish together;
  // stable, so that equal costs keep the manifest's order on every rank.
  std::stable_sort(plan.order.begin(), plan.order.end(), [&](std::size_t a, std::size_t b) {
    return plan.unit_cost[a] > plan.unit_cost[b];
  });
  return plan;
}

std::optional<shadow::CityAtlasUnit> verify_unit_file(const CityAtlasPlan& plan, std::size_t i,
                                                      std::string* why) {
  const shadow::CityAtlasUnit& u = plan.manifest.units.at(i);
  const fs::path file = plan.request.out_dir / u.file;
  auto fail = [&](const std::string& reason) -> std::optional<shadow::CityAtlasUnit> {
    if (why) *why = reason;
    return std::nullopt;
  };
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) return fail("missing");
  try {
    const shadow::Atlas atlas = shadow::Atlas::open(file, plan.unit_bundle_id[i]);
    if (atlas.slot_count() != u.slot_count)
      return fail(file.string() + ": " + std::to_string(atlas.slot_count()) + " slots, not " +
                  std::to_string(u.slot_count));
    for (std::size_t k = 0; k < u.slot_count; ++k) {
      if (atlas.slot(k).time != plan.manifest.slot_times[u.first_slot + k])
        return fail(file.string() + ": slot " + std::to_string(k) + " is at another time");
    }
    if (atlas.grid().resolution_m != plan.manifest.resolution_m)
      return fail(file.string() + ": another resolution");
  } catch (const Error& e) {  // InputError for a broken file; any refusal means "rebuild"
    return fail(e.what());
  }
  shadow::CityAtlasUnit out = u;
  out.sha256 = sha256_file(file);
  out.bytes = fs::file_size(file);
  return out;
}

double process_cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

UnitResult run_unit(const CityAtlasPlan& plan, std::size_t i) {
  if (auto kept = verify_unit_file(plan, i)) return {std::move(*kept), false};
  shadow::CityAtlasUnit u = plan.manifest.units.at(i);
  const fs::path file = plan.request.out_dir / u.file;
  fs::create_directories(file.parent_path());  // prepare_output made it; cheap when it exists
  const auto first = plan.manifest.slot_times.begin() + static_cast<std::ptrdiff_t>(u.first_slot);
  const std::vector<shadow::UtcTime> times(first,
                                           first + static_cast<std::ptrdiff_t>(u.slot_count));
  // Process CPU time: the rasteriser runs on TBB's workers too, which a thread clock misses.
  const double cpu0 = process_cpu_seconds();
  const shadow::AtlasData data = shadow::build_tile_atlas(plan.request.city_dir, plan.city,
                                                          u.tile_id, times, plan.request.tile);
  shadow::write_atlas(data, file);
  u.cpu_s = process_cpu_seconds() - cpu0;
  u.sha256 = sha256_file(file);
  u.bytes = fs::file_size(file);
  return {std::move(u), true};
}

std::size_t prepare_output(const CityAtlasPlan& plan) {
  std::size_t removed = 0;
  for (const auto& tile : plan.city.tiles) {
    const fs::path dir = plan.request.out_dir / "tiles" / tile.id;
    fs::create_directories(dir);
    for (const auto& entry : fs::directory_iterator(dir)) {
      const std::string name = entry.path().filename().string();
      if (name.starts_with(".") && name.find(".atlas.tmp-") != std::string::npos)
        removed += fs::remove(entry.path()) ? 1 : 0;
    }
  }
  return removed;
}

CityAtlasRunResult finish_city_atlas(const CityAtlasPlan& plan,
                                     const std::vector<UnitResult>& results) {
  CityAtlasRunResult out;
  out.manifest = plan.manifest;
  for (std::size_t i = 0; i < results.size(); ++i) {
    shadow::CityAtlasUnit u = results[i].unit;
    if (results[i].computed) {
      ++out.computed;
    } else {
      ++out.skipped;
      // A kept unit's cost is the one recorded when it was built, if atlas.json has it.
      for (const auto& p : plan.previous_units) {
        if (p.file == u.file && p.sha256 == u.sha256) u.cpu_s = p.cpu_s;
      }
    }
    out.manifest.units[i] = std::move(u);
  }
  shadow::write_city_atlas_manifest(out.manifest, plan.request.out_dir);
  return out;
}

CityAtlasRunResult run_city_atlas_local(const CityAtlasRequest& request,
                                        const UnitProgress& progress) {
  const CityAtlasPlan plan = plan_city_atlas(request);
  prepare_output(plan);
  std::vector<UnitResult> results(plan.manifest.units.size());
  std::size_t done = 0;
  for (const std::size_t i : plan.order) {
    results[i] = run_unit(plan, i);
    if (progress) progress(++done, results.size());
  }
  return finish_city_atlas(plan, results);
}

bool launched_by_mpi() {
  // mpirun (OpenMPI's launcher), srun --mpi=pmix, srun --mpi=pmi2.
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK"}) {
    if (std::getenv(name) != nullptr) return true;
  }
  return false;
}

CityAtlasRunResult run_city_atlas(const CityAtlasRequest& request, const UnitProgress& progress) {
  return launched_by_mpi() ? run_city_atlas_mpi(request, progress)
                           : run_city_atlas_local(request, progress);
}

}  // namespace helio::app
