// Raster DEMs read with GDAL; cells brought into the local frame with PROJ.
#include "helio/mapping/dem.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/mapping/georeference.hpp"

#include <gdal_priv.h>
#include <ogr_spatialref.h>
#include <proj.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace helio::mapping {
namespace {

/// Points sampled along each side of a footprint box for the coverage check: PROJ maps
/// straight local edges to slightly curved DEM-grid edges.
constexpr int kEdgeSamples = 16;
/// Vertices within this of a building's lowest vertex form its base, metres.
constexpr double kBaseToleranceM = 0.01;

GDALDataset* open_raster(const std::filesystem::path& path) {
  GDALAllRegister();
  CPLPushErrorHandler(CPLQuietErrorHandler);
  auto* ds = static_cast<GDALDataset*>(
      GDALOpenEx(path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY, nullptr, nullptr, nullptr));
  CPLPopErrorHandler();
  return ds;
}

/// Point-in-polygon by crossing parity (pixel space).
bool inside(const std::vector<Eigen::Vector2d>& poly, const Eigen::Vector2d& p) {
  bool in = false;
  for (std::size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
    const Eigen::Vector2d &a = poly[i], &b = poly[j];
    if ((a.y() > p.y()) != (b.y() > p.y()) &&
        p.x() < a.x() + (p.y() - a.y()) * (b.x() - a.x()) / (b.y() - a.y())) {
      in = !in;
    }
  }
  return in;
}

}  // namespace

bool is_raster_dem(const std::filesystem::path& path) {
  GDALDataset* ds = open_raster(path);
  const bool raster = ds != nullptr && ds->GetRasterCount() > 0;
  if (ds != nullptr) GDALClose(ds);
  return raster;
}

struct Dem::Impl {
  std::string file;
  int nx = 0, ny = 0;
  double gt[6] = {}, inv[6] = {};
  std::vector<float> z;  ///< Row-major, ny rows of nx samples.
  bool has_nodata = false;
  double nodata = 0;
  PJ_CONTEXT* ctx = nullptr;
  PJ* dem_to_geo = nullptr;  ///< Normalised: DEM (x east, y north) <-> (lon, lat) degrees.
  std::unique_ptr<Georeference> frame;  ///< Geographic <-> local frame.

  ~Impl() {
    if (dem_to_geo) proj_destroy(dem_to_geo);
    if (ctx) proj_context_destroy(ctx);
  }
  bool valid(int i, int j) const {
    const float v = z[static_cast<std::size_t>(j) * nx + i];
    return std::isfinite(v) && !(has_nodata && v == static_cast<float>(nodata));
  }
  float at(int i, int j) const { return z[static_cast<std::size_t>(j) * nx + i]; }
  /// Local metres to pixel coordinates (column, row; sample centres at i + 0.5).
  Eigen::Vector2d to_pixel(const Eigen::Vector3d& local) const {
    const GeoPoint g = frame->local_to_geographic(local);
    PJ_COORD c = proj_trans(dem_to_geo, PJ_INV, proj_coord(g.lon_deg, g.lat_deg, 0, 0));
    double px = 0, py = 0;
    GDALApplyGeoTransform(const_cast<double*>(inv), c.xy.x, c.xy.y, &px, &py);
    return {px, py};
  }
  /// Sample (i, j) at height h to local metres.
  Eigen::Vector3d to_local(double px, double py, double h) const {
    double x = 0, y = 0;
    GDALApplyGeoTransform(const_cast<double*>(gt), px, py, &x, &y);
    PJ_COORD c = proj_trans(dem_to_geo, PJ_FWD, proj_coord(x, y, 0, 0));
    return frame->geographic_to_local({c.lp.phi, c.lp.lam, h});
  }
  /// Bilinear height between sample centres at pixel position p (clamped to the grid).
  double height_at(const Eigen::Vector2d& p) const {
    const double fx = std::clamp(p.x() - 0.5, 0.0, nx - 1.0);
    const double fy = std::clamp(p.y() - 0.5, 0.0, ny - 1.0);
    const int i = std::min(static_cast<int>(fx), nx - 2 < 0 ? 0 : nx - 2);
    const int j = std::min(static_cast<int>(fy), ny - 2 < 0 ? 0 : ny - 2);
    const int i1 = std::min(i + 1, nx - 1), j1 = std::min(j + 1, ny - 1);
    const double tx = fx - i, ty = fy - j;
    return (1 - ty) * ((1 - tx) * at(i, j) + tx * at(i1, j)) +
           ty * ((1 - tx) * at(i, j1) + tx * at(i1, j1));
  }
};

Dem::~Dem() = default;
Dem::Dem(Dem&&) noexcept = default;
Dem& Dem::operator=(Dem&&) noexcept = default;

Dem::Dem(const std::filesystem::path& path, const GeoPoint& origin)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.file = path.string();
  GDALDataset* ds = open_raster(path);
  if (ds == nullptr || ds->GetRasterCount() < 1) {
    if (ds != nullptr) GDALClose(ds);
    throw InputError(m.file + ": GDAL cannot read it as a raster DEM");
  }
  const OGRSpatialReference* srs = ds->GetSpatialRef();
  const bool has_gt = ds->GetGeoTransform(m.gt) == CE_None;
  if (srs == nullptr || srs->IsEmpty() || !has_gt) {
    GDALClose(ds);
    throw CrsError(m.file + ": the DEM has no CRS" +
                   std::string(has_gt ? "" : " and no geotransform") +
                   "; give a raster with a CRS (e.g. a GeoTIFF with its EPSG code)");
  }
  char* wkt = nullptr;
  const char* options[] = {"FORMAT=WKT2_2019", nullptr};
  srs->exportToWkt(&wkt, options);
  crs_ = wkt != nullptr ? wkt : "";
  CPLFree(wkt);
  m.nx = ds->GetRasterXSize();
  m.ny = ds->GetRasterYSize();
  GDALRasterBand* band = ds->GetRasterBand(1);
  int has_nodata = 0;
  m.nodata = band->GetNoDataValue(&has_nodata);
  m.has_nodata = has_nodata != 0;
  m.z.resize(static_cast<std::size_t>(m.nx) * m.ny);
  const CPLErr err =
      band->RasterIO(GF_Read, 0, 0, m.nx, m.ny, m.z.data(), m.nx, m.ny, GDT_Float32, 0, 0);
  GDALClose(ds);
  if (err != CE_None) throw InputError(m.file + ": reading band 1 failed");
  if (!GDALInvGeoTransform(m.gt, m.inv)) throw InputError(m.file + ": singular geotransform");

  m.ctx = proj_context_create();
  proj_context_set_enable_network(m.ctx, 0);
  proj_log_level(m.ctx, PJ_LOG_NONE);
  PJ* raw = proj_create_crs_to_crs(m.ctx, crs_.c_str(), "EPSG:4326", nullptr);
  if (raw == nullptr) throw CrsError(m.file + ": PROJ cannot convert the DEM's CRS to WGS 84");
  m.dem_to_geo = proj_normalize_for_visualization(m.ctx, raw);
  proj_destroy(raw);
  if (m.dem_to_geo == nullptr) throw CrsError(m.file + ": PROJ cannot normalise the DEM's CRS");
  m.frame = std::make_unique<Georeference>("EPSG:4326", origin);
}

void Dem::check_covers(const Eigen::AlignedBox2d& footprint) const {
  const Impl& m = *impl_;
  Eigen::AlignedBox2d pixels;
  Eigen::AlignedBox2d uncovered;
  const Eigen::Vector2d lo = footprint.min(), hi = footprint.max();
  for (int s = 0; s <= kEdgeSamples; ++s) {
    const double t = static_cast<double>(s) / kEdgeSamples;
    const double x = lo.x() + t * (hi.x() - lo.x()), y = lo.y() + t * (hi.y() - lo.y());
    for (const Eigen::Vector2d& q : {Eigen::Vector2d(x, lo.y()), Eigen::Vector2d(x, hi.y()),
                                     Eigen::Vector2d(lo.x(), y), Eigen::Vector2d(hi.x(), y)}) {
      const Eigen::Vector2d p = m.to_pixel({q.x(), q.y(), 0});
      pixels.extend(p);
      const bool in = p.x() >= 0.5 && p.x() <= m.nx - 0.5 && p.y() >= 0.5 && p.y() <= m.ny - 0.5;
      if (!in) uncovered.extend(q);
    }
  }
  if (!uncovered.isEmpty()) {
    std::ostringstream os;
    os.precision(1);
    os << std::fixed << m.file << ": the DEM does not cover the city: its footprint reaches "
       << "x " << uncovered.min().x() << " to " << uncovered.max().x() << " m, y "
       << uncovered.min().y() << " to " << uncovered.max().y()
       << " m (local frame) outside the DEM's samples";
    throw InputError(os.str());
  }
  const int i0 = std::max(0, static_cast<int>(std::floor(pixels.min().x() - 0.5)));
  const int j0 = std::max(0, static_cast<int>(std::floor(pixels.min().y() - 0.5)));
  const int i1 = std::min(m.nx - 1, static_cast<int>(std::ceil(pixels.max().x() - 0.5)));
  const int j1 = std::min(m.ny - 1, static_cast<int>(std::ceil(pixels.max().y() - 0.5)));
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i)
      if (!m.valid(i, j)) {
        std::ostringstream os;
        os << m.file << ": nodata at column " << i << ", row " << j
           << " inside the city's footprint";
        throw InputError(os.str());
      }
}

double Dem::lowest_under(const Building& building) const {
  const Impl& m = *impl_;
  double base = std::numeric_limits<double>::infinity();
  for (const auto& v : building.vertices) base = std::min(base, v.z());
  auto at_base = [&](std::uint32_t k) {
    return building.vertices[k].z() <= base + kBaseToleranceM;
  };
  std::vector<Eigen::Vector2d> pixel(building.vertices.size());
  double lowest = std::numeric_limits<double>::infinity();
  Eigen::Vector2d lowest_at(0, 0);
  for (std::uint32_t k = 0; k < building.vertices.size(); ++k) {
    pixel[k] = m.to_pixel(building.vertices[k]);
    const double h = m.height_at(pixel[k]);
    if (at_base(k) && h < lowest) {
      lowest = h;
      lowest_at = pixel[k];
    }
  }
  // Samples whose centre lies inside the base (the triangles lying at the lowest height).
  for (const auto& t : building.triangles) {
    if (!(at_base(t[0]) && at_base(t[1]) && at_base(t[2]))) continue;
    const std::vector<Eigen::Vector2d> tri{pixel[t[0]], pixel[t[1]], pixel[t[2]]};
    Eigen::AlignedBox2d box;
    for (const auto& p : tri) box.extend(p);
    const int i0 = std::max(0, static_cast<int>(std::floor(box.min().x())));
    const int j0 = std::max(0, static_cast<int>(std::floor(box.min().y())));
    const int i1 = std::min(m.nx - 1, static_cast<int>(std::ceil(box.max().x())));
    const int j1 = std::min(m.ny - 1, static_cast<int>(std::ceil(box.max().y())));
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) {
        const Eigen::Vector2d c(i + 0.5, j + 0.5);
        if (m.valid(i, j) && m.at(i, j) < lowest && inside(tri, c)) {
          lowest = m.at(i, j);
          lowest_at = c;
        }
      }
  }
  return m.to_local(lowest_at.x(), lowest_at.y(), lowest).z();
}

Building Dem::mesh(const Eigen::AlignedBox2d& box) const {
  const Impl& m = *impl_;
  Eigen::AlignedBox2d pixels;
  for (const auto& c :
       {box.corner(Eigen::AlignedBox2d::BottomLeft), box.corner(Eigen::AlignedBox2d::BottomRight),
        box.corner(Eigen::AlignedBox2d::TopLeft), box.corner(Eigen::AlignedBox2d::TopRight)}) {
    pixels.extend(m.to_pixel({c.x(), c.y(), 0}));
  }
  const int i0 = std::max(0, static_cast<int>(std::floor(pixels.min().x() - 1)));
  const int j0 = std::max(0, static_cast<int>(std::floor(pixels.min().y() - 1)));
  const int i1 = std::min(m.nx - 1, static_cast<int>(std::ceil(pixels.max().x())));
  const int j1 = std::min(m.ny - 1, static_cast<int>(std::ceil(pixels.max().y())));
  Building t;
  t.id = "terrain";
  if (i1 <= i0 || j1 <= j0) return t;
  const int w = i1 - i0 + 1;
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i)
      t.vertices.push_back(m.to_local(i + 0.5, j + 0.5, m.valid(i, j) ? m.at(i, j) : 0.0));
  auto index = [&](int i, int j) { return static_cast<std::uint32_t>((j - j0) * w + (i - i0)); };
  for (int j = j0; j < j1; ++j)
    for (int i = i0; i < i1; ++i) {
      if (!(m.valid(i, j) && m.valid(i + 1, j) && m.valid(i, j + 1) && m.valid(i + 1, j + 1)))
        continue;
      t.triangles.push_back({index(i, j), index(i + 1, j), index(i + 1, j + 1)});
      t.triangles.push_back({index(i, j), index(i + 1, j + 1), index(i, j + 1)});
    }
  return t;
}

}  // namespace helio::mapping
