// GIS outputs (docs/gis.md): GeoTIFF rasters through GDAL on a grid of the bundle's or city's
// projected CRS, the ENU -> ECEF placement of a local frame (PROJ), and 3D Tiles 1.1 tilesets.
//
// A bundle's local frame is PROJ's topocentric frame about its origin (x east, y true north):
// it is turned against the CRS grid by the meridian convergence (Berlin in EPSG:25833: -1.3
// degrees, 9 m over 400 m) and scaled by the projection's scale factor, so a raster of the
// local grid is never written with a geotransform as if it were a CRS grid. The rasters are
// written on a north-up grid of the CRS instead, each cell taking the value at (or, for
// sun-hours, of the local cell that holds) its centre converted into the local frame.
#pragma once

#include "helio/mapping/bundle.hpp"
#include "helio/mapping/mesh_export.hpp"

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace helio::app {

/// A north-up raster of a projected CRS: cell (col, row) spans easting
/// [x_min + col * res, +res) and northing [y_max - (row + 1) * res, y_max - row * res).
struct CrsRaster {
  std::string crs;  ///< "EPSG:25833" or any CRS PROJ and GDAL know.
  double x_min_m = 0, y_max_m = 0, resolution_m = 1;
  std::uint32_t cols = 0, rows = 0;

  /// Easting, northing of the centre of cell (col, row).
  Eigen::Vector2d centre(std::uint32_t col, std::uint32_t row) const {
    return {x_min_m + (col + 0.5) * resolution_m, y_max_m - (row + 0.5) * resolution_m};
  }
  std::size_t cells() const { return std::size_t{cols} * rows; }
};

/// Converts between a projected CRS (easting, northing, height) and a bundle's local frame
/// with PROJ (mapping::Georeference one way, its geographic inverse the other).
class CrsFrame {
 public:
  /// Throws CrsError for a CRS PROJ does not know or one that is not projected.
  CrsFrame(const std::string& crs, const mapping::GeoPoint& origin);
  ~CrsFrame();
  CrsFrame(CrsFrame&&) noexcept;
  CrsFrame& operator=(CrsFrame&&) noexcept;

  Eigen::Vector3d to_local(const Eigen::Vector3d& crs) const;
  Eigen::Vector3d to_crs(const Eigen::Vector3d& local) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The CRS raster covering a local box (x, y of `local_extent`, at height z_m): the envelope
/// of the box's corners in the CRS, rounded outwards to multiples of the resolution.
CrsRaster crs_raster_over(const CrsFrame& frame, const std::string& crs,
                          const Eigen::AlignedBox2d& local_extent, double z_m, double resolution);

/// Nodata values of the GeoTIFFs: Float32 rasters -9999, Byte rasters 255.
inline constexpr double kFloatNodata = -9999.0;
inline constexpr std::uint8_t kByteNodata = 255;

/// Writes one band (row-major, row 0 = north) as a GeoTIFF through GDAL's GTiff driver,
/// atomically (temporary sibling, renamed into place). Float32: NaN cells are written as
/// kFloatNodata. Throws CrsError when GDAL cannot take the CRS, InputError when the file
/// cannot be written (naming it), RangeError when the size does not match.
void write_geotiff_float(const std::filesystem::path& file, const CrsRaster& raster,
                         const std::vector<double>& values, const std::string& description);
void write_geotiff_byte(const std::filesystem::path& file, const CrsRaster& raster,
                        const std::vector<std::uint8_t>& values, const std::string& description);

/// Fails early (before any computation) when `file` cannot be written: no .tif/.tiff
/// extension, or a directory that does not exist. Throws InputError naming the file.
void check_geotiff_path(const std::filesystem::path& file);

/// ENU -> ECEF (WGS 84 geocentric, metres) of the topocentric frame about `origin`, from
/// PROJ's inverse topocentric conversion (the frame's origin and 100 km along each axis).
/// Column-major as glTF and 3D Tiles store matrices: m[4 * col + row].
std::array<double, 16> enu_to_ecef(const mapping::GeoPoint& origin);

/// The georeference glTF outputs carry (asset.extras.georeference, docs/gis.md).
mapping::GltfGeoreference gltf_georeference(const std::string& crs,
                                            const mapping::GeoPoint& origin);

/// One tile of a tileset: its meshes in the tileset's frame (local ENU metres, z up), each
/// named by its building id; attributes become properties of the building class.
struct TilesetTile {
  std::string id;
  std::vector<mapping::ExportMesh> meshes;
};

/// What write_tileset wrote.
struct TilesetSummary {
  std::size_t tiles = 0, buildings = 0, triangles = 0;
};

/// Writes a 3D Tiles 1.1 tileset into `dir` atomically (built in a temporary sibling
/// directory, then swapped in): tileset.json with a root transform ENU -> ECEF of `origin`,
/// one child per tile with content tiles/<id>.glb; each glb holds one primitive per tile with
/// _FEATURE_ID_0 per vertex (EXT_mesh_features) and a property table of the buildings
/// (EXT_structural_metadata). Throws InputError when `dir` exists and is not a tileset
/// directory written before (no tileset.json) and not empty, or cannot be written.
TilesetSummary write_tileset(const std::filesystem::path& dir, const std::string& crs,
                             const mapping::GeoPoint& origin,
                             const std::vector<TilesetTile>& tiles);

/// The meshes of a bundle for a tileset: one per building with attributes building_id,
/// parent_id, height_m (highest minus lowest vertex), source_height_m (NaN: none), storeys
/// (-1: none); a building without triangles is kept (a row of the property table that no
/// vertex points at, height_m NaN) so that every building of the bundle has its row.
std::vector<mapping::ExportMesh> bundle_tileset_meshes(const mapping::CityBundle& bundle);

}  // namespace helio::app
