// A deterministic synthetic city: a street grid of blocks filled with building footprints
// (rectangles and L-shapes) and their solids (flat roofs, and gable roofs on some rectangles),
// written as CityJSON 2.0 in EPSG:25833. Its footprint-area and height distributions are the
// empirical quantile functions of the 295 real Berlin LoD2 buildings bundled in
// assets/cities/berlin (printed by bench/fit_city_statistics.cpp); the share of the ground the
// buildings cover is that of the bundled Kreuzberg tile. docs/synthetic_city.md has the figures
// and the assumptions that are not fitted (street width, block size, shapes, roofs).
//
// Same options (seed included) -> the same buildings and a byte-identical file, on any platform:
// the random numbers come from SplitMix64 (no standard-library distribution, whose output the
// C++ standard leaves to the implementation) and coordinates are whole millimetres.
#pragma once

#include <cstdint>
#include <ostream>
#include <string>
#include <vector>

namespace helio::synthetic {

/// A point in the city's CRS, whole millimetres east and north of the city's south-west corner.
struct PointMm {
  std::int64_t x = 0;
  std::int64_t y = 0;
};

enum class Roof : std::uint8_t { kFlat, kGable };

/// One building: a simple footprint polygon (counter-clockwise, axis-aligned edges) extruded
/// from the ground to its height, flat or (rectangles only) with a gable roof whose ridge runs
/// along the longer side at the building's height.
struct SyntheticBuilding {
  std::string id;
  std::vector<PointMm> footprint;
  std::int64_t height_mm = 0;  ///< Ridge (or flat roof) above the ground.
  std::int64_t eave_mm = 0;    ///< Gable roofs: top of the walls above the ground.
  Roof roof = Roof::kFlat;
};

struct SyntheticCityOptions {
  std::uint64_t seed = 1;
  std::int64_t west_m = 400000;    ///< South-west corner, EPSG:25833 metres (inside Berlin's
  std::int64_t south_m = 5810000;  ///< range; whole kilometres so 1 km tiles align with it).
  std::int64_t width_m = 10000;    ///< East-west extent (default 10 x 10 km = 100 km^2).
  std::int64_t depth_m = 10000;    ///< North-south extent.
};

/// The city's buildings, in generation order (block by block from the south-west).
std::vector<SyntheticBuilding> generate_city(const SyntheticCityOptions& options);

/// Footprint area, square metres (shoelace).
double footprint_area_m2(const SyntheticBuilding& building);

/// The buildings whose footprint's first vertex lies in [x0, x1) x [y0, y1) (metres from the
/// city's south-west corner): a part of the same city.
std::vector<SyntheticBuilding> select_part(const std::vector<SyntheticBuilding>& buildings,
                                           double x0_m, double y0_m, double x1_m, double y1_m);

/// Writes `buildings` as CityJSON 2.0 (EPSG:25833, a millimetre transform, one LoD2 Solid per
/// building, ground at the fitted Berlin ground height).
void write_cityjson(const std::vector<SyntheticBuilding>& buildings,
                    const SyntheticCityOptions& options, std::ostream& out);

}  // namespace helio::synthetic
