// The shadow atlas of a city of tiles (docs/atlas.md, "A city's atlas"; docs/cluster.md),
// computed in work units: one tile and a run of consecutive slots, each written atomically to
// its own file (shadow/city_atlas.hpp gives the layout), the manifest atlas.json last.
//
// The same run on one process (run_city_atlas_local, units one after the other, each using
// every core through TBB) or on MPI ranks (run_city_atlas_mpi, src/city_atlas_mpi.cpp: rank 0
// hands out units on request, largest estimated cost first, and computes too). run_city_atlas
// picks MPI only when the process was started by mpirun or srun, so other commands and tests
// never initialise MPI.
//
// Resumable: a unit whose file exists, verifies (Atlas::open: structure and SHA-256), belongs to
// the tile's bundle and has the unit's slot times and resolution is kept; any other is
// computed again. An atlas directory of another city (its atlas.json's city_digest is not the
// city's) is refused.
#pragma once

#include "helio/mapping/city.hpp"
#include "helio/shadow/city_atlas.hpp"
#include "helio/shadow/time.hpp"

#include <cstddef>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace helio::app {

/// Slots per work unit when not given: a unit of a 1 km tile at 1 m is then about 8 slots of
/// a few tens of MB each, small enough to hold one in memory per rank, and a day of 15-min
/// slots gives each tile 6 to 9 units to spread over ranks.
inline constexpr std::size_t kDefaultSlotsPerUnit = 8;

/// What `helio atlas CITY` takes.
struct CityAtlasRequest {
  std::filesystem::path city_dir;
  std::filesystem::path out_dir;
  shadow::UtcTime start;
  shadow::UtcTime end;
  double step_s = 900;  ///< Slot spacing, seconds.
  std::size_t slots_per_unit = kDefaultSlotsPerUnit;
  shadow::TileAtlasOptions tile;
};

/// The work of a run, the same on every rank (computed from the city's files).
struct CityAtlasPlan {
  CityAtlasRequest request;
  mapping::CityManifest city;
  /// Header of the manifest and the units (tile, slots, file); sha256, bytes and cpu_s empty.
  shadow::CityAtlasManifest manifest;
  std::vector<std::string> unit_bundle_id;  ///< Per unit: the bundle id of its tile.
  std::vector<double> unit_cost;            ///< Per unit: estimated CPU time, seconds.
  std::vector<std::size_t> order;           ///< Unit indices, largest estimated cost first.
  /// The units of atlas.json as found before the run (cpu_s of units kept from it).
  std::vector<shadow::CityAtlasUnit> previous_units;
};

/// Reads the city, chooses the slots (daylight at the origin of the tile nearest the city's
/// centre), cuts every tile's slots into units and orders them. Throws InputError for a city
/// that cannot be read or an atlas directory of another city, RangeError for bad options or
/// when the sun is below the horizon at every slot.
CityAtlasPlan plan_city_atlas(const CityAtlasRequest& request);

/// What became of one unit.
struct UnitResult {
  shadow::CityAtlasUnit unit;  ///< With sha256, bytes and cpu_s (0 when kept).
  bool computed = false;       ///< False: a valid file was already there and was kept.
};

/// The record of unit `i`'s file when it exists and is valid (see above), else nullopt with
/// the reason ("missing", or what failed) in *why.
std::optional<shadow::CityAtlasUnit> verify_unit_file(const CityAtlasPlan& plan, std::size_t i,
                                                      std::string* why = nullptr);

/// Unit `i`: kept when its file is valid, else built (build_tile_atlas) and written
/// atomically; cpu_s is the CPU time of the process over the build (docs/cluster.md).
UnitResult run_unit(const CityAtlasPlan& plan, std::size_t i);

/// What a run did.
struct CityAtlasRunResult {
  shadow::CityAtlasManifest manifest;  ///< As written (empty on MPI ranks other than 0).
  std::size_t computed = 0;
  std::size_t skipped = 0;
  int ranks = 1;
  bool is_root = true;  ///< False on MPI ranks other than 0, which write and print nothing.
};

/// Called on the single process or rank 0 after each unit: (units done, units total).
using UnitProgress = std::function<void(std::size_t, std::size_t)>;

/// Creates the output's directory of every tile and removes the temporary siblings
/// (".<unit>.atlas.tmp-...") that a run killed while writing a unit left there; returns how
/// many it removed. Called once before the units are handed out, so it never meets a live
/// write of this run.
std::size_t prepare_output(const CityAtlasPlan& plan);

/// Fills the manifest's units from `results` (indexed like plan.manifest.units), writes
/// atlas.json last, and counts computed and skipped units.
CityAtlasRunResult finish_city_atlas(const CityAtlasPlan& plan,
                                     const std::vector<UnitResult>& results);

/// The run on this process alone, units in plan order.
CityAtlasRunResult run_city_atlas_local(const CityAtlasRequest& request,
                                        const UnitProgress& progress = {});

/// The run on the ranks of MPI_COMM_WORLD (initialises and finalises MPI).
CityAtlasRunResult run_city_atlas_mpi(const CityAtlasRequest& request,
                                      const UnitProgress& progress = {});

/// True when the environment says mpirun or srun started this process (OMPI_COMM_WORLD_SIZE,
/// PMIX_RANK or PMI_RANK set).
bool launched_by_mpi();

/// run_city_atlas_mpi when launched_by_mpi(), else run_city_atlas_local.
CityAtlasRunResult run_city_atlas(const CityAtlasRequest& request,
                                  const UnitProgress& progress = {});

/// CPU time of this process, seconds (CLOCK_PROCESS_CPUTIME_ID).
double process_cpu_seconds();

}  // namespace helio::app
