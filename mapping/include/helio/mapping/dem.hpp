// Terrain from a raster DEM (any raster GDAL reads; GeoTIFF first): heights on a grid in the
// DEM's own CRS, brought into the bundle's local frame with PROJ (docs/import.md, "Terrain").
#pragma once

#include "helio/mapping/city_model.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace helio::mapping {

/// True when GDAL opens the file as a raster (a DEM), false for anything else (a mesh).
bool is_raster_dem(const std::filesystem::path& path);

/// One DEM band read with GDAL; heights in the DEM's vertical datum, treated like the
/// sources' heights (carried through, see georeference.hpp).
class Dem {
 public:
  /// Reads band 1, its geotransform and CRS. InputError when GDAL cannot read it; CrsError
  /// naming the file when it has no CRS. `origin` is the bundle's local frame.
  Dem(const std::filesystem::path& path, const GeoPoint& origin);
  ~Dem();
  Dem(Dem&&) noexcept;
  Dem& operator=(Dem&&) noexcept;

  /// InputError naming the file and the uncovered extent (local metres) unless every point
  /// of `footprint` (local metres) lies within the DEM's sample centres and no sample the
  /// footprint needs is nodata.
  void check_covers(const Eigen::AlignedBox2d& footprint) const;
  /// Local z of the lowest terrain under a building's base (its vertices within 1 cm of its
  /// lowest one, local metres): the lowest of the DEM samples whose centre lies inside a
  /// base triangle and of the terrain (bilinear between samples) at the base vertices.
  double lowest_under(const Building& building) const;
  /// The DEM's samples within `box` (local metres) as a triangle mesh in the local frame,
  /// two triangles per square of four valid samples.
  Building mesh(const Eigen::AlignedBox2d& box) const;
  const std::string& crs() const { return crs_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string crs_;
};

}  // namespace helio::mapping
