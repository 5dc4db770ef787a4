// GeoTIFF rasters through GDAL's GTiff driver (GDAL 3.6): one band, north-up geotransform,
// the CRS as WKT from GDAL's own OSR, nodata set; written under a temporary name and renamed.
#include "helio/app/gis.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/mapping/files.hpp"

#include <cpl_conv.h>
#include <cpl_error.h>
#include <gdal.h>
#include <ogr_srs_api.h>

#include <cmath>
#include <mutex>
#include <string>

namespace helio::app {
namespace {

std::string gdal_message() {
  const char* m = CPLGetLastErrorMsg();
  return m && *m ? std::string(": ") + m : std::string();
}

/// The CRS as WKT (GDAL's OSR from the user's "EPSG:N"); CrsError when GDAL does not know it.
std::string crs_wkt(const std::string& crs) {
  OGRSpatialReferenceH srs = OSRNewSpatialReference(nullptr);
  if (OSRSetFromUserInput(srs, crs.c_str()) != OGRERR_NONE) {
    OSRDestroySpatialReference(srs);
    throw CrsError("GDAL does not know the CRS '" + crs + "'" + gdal_message());
  }
  char* wkt = nullptr;
  const char* options[] = {"FORMAT=WKT2_2019", nullptr};
  OSRExportToWktEx(srs, &wkt, options);
  std::string out = wkt ? wkt : "";
  CPLFree(wkt);
  OSRDestroySpatialReference(srs);
  if (out.empty()) throw CrsError("GDAL cannot write the CRS '" + crs + "' as WKT");
  return out;
}

/// Creates the file at `path`, georeferences it and writes `data` (GDT `type`) as band 1.
void write_band(const std::filesystem::path& path, const std::filesystem::path& target,
                const CrsRaster& r, GDALDataType type, void* data, double nodata,
                const std::string& description) {
  static std::once_flag registered;
  std::call_once(registered, [] { GDALAllRegister(); });
  GDALDriverH driver = GDALGetDriverByName("GTiff");
  if (!driver) throw InputError(target.string() + ": GDAL has no GTiff driver");
  const std::string wkt = crs_wkt(r.crs);
  const char* options[] = {"COMPRESS=DEFLATE", nullptr};
  CPLErrorReset();
  GDALDatasetH ds = GDALCreate(driver, path.c_str(), int(r.cols), int(r.rows), 1, type,
                               const_cast<char**>(options));
  if (!ds) throw InputError(target.string() + ": cannot create the GeoTIFF" + gdal_message());
  // North-up: origin at the north-west corner, rows going south.
  double gt[6] = {r.x_min_m, r.resolution_m, 0, r.y_max_m, 0, -r.resolution_m};
  bool ok = GDALSetGeoTransform(ds, gt) == CE_None && GDALSetProjection(ds, wkt.c_str()) == CE_None;
  GDALRasterBandH band = GDALGetRasterBand(ds, 1);
  ok = ok && GDALSetRasterNoDataValue(band, nodata) == CE_None;
  GDALSetDescription(band, description.c_str());
  ok = ok && GDALRasterIO(band, GF_Write, 0, 0, int(r.cols), int(r.rows), data, int(r.cols),
                          int(r.rows), type, 0, 0) == CE_None;
  std::string message = gdal_message();
  CPLErrorReset();
  GDALClose(ds);  // flushes; GDAL 3.6's GDALClose returns nothing, so ask its error state
  if (CPLGetLastErrorType() >= CE_Failure) ok = false, message = gdal_message();
  if (!ok) throw InputError(target.string() + ": GDAL could not write the GeoTIFF" + message);
}

void check_size(const std::filesystem::path& file, const CrsRaster& r, std::size_t n) {
  if (n != r.cells() || r.cols == 0 || r.rows == 0) {
    throw RangeError(file.string() + ": raster of " + std::to_string(r.cols) + " x " +
                     std::to_string(r.rows) + " cells given " + std::to_string(n) + " values");
  }
}

}  // namespace

void check_geotiff_path(const std::filesystem::path& file) {
  std::string ext = file.extension().string();
  for (auto& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext != ".tif" && ext != ".tiff") {
    throw InputError(file.string() + ": a GeoTIFF needs the extension .tif or .tiff");
  }
  const auto dir = file.has_parent_path() ? file.parent_path() : std::filesystem::path(".");
  if (!std::filesystem::is_directory(dir)) {
    throw InputError(file.string() + ": directory " + dir.string() + " does not exist");
  }
}

void write_geotiff_float(const std::filesystem::path& file, const CrsRaster& raster,
                         const std::vector<double>& values, const std::string& description) {
  check_size(file, raster, values.size());
  std::vector<float> band(values.size());
  for (std::size_t i = 0; i < values.size(); ++i)
    band[i] = std::isnan(values[i]) ? float(kFloatNodata) : float(values[i]);
  write_file_atomically(file, [&](const std::filesystem::path& tmp) {
    write_band(tmp, file, raster, GDT_Float32, band.data(), kFloatNodata, description);
  });
}

void write_geotiff_byte(const std::filesystem::path& file, const CrsRaster& raster,
                        const std::vector<std::uint8_t>& values, const std::string& description) {
  check_size(file, raster, values.size());
  std::vector<std::uint8_t> band = values;
  write_file_atomically(file, [&](const std::filesystem::path& tmp) {
    write_band(tmp, file, raster, GDT_Byte, band.data(), kByteNodata, description);
  });
}

}  // namespace helio::app
