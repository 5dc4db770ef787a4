// Frames for the GIS outputs: a projected CRS against a bundle's local frame, the CRS raster
// over a local box, and the ENU -> ECEF placement of a frame, all through PROJ.
#include "helio/app/gis.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/mapping/georeference.hpp"

#include <proj.h>

#include <cmath>
#include <sstream>

namespace helio::app {

struct CrsFrame::Impl {
  mapping::Georeference georef;  // CRS -> local (the import's own conversion)
  PJ_CONTEXT* ctx = nullptr;
  PJ* geo_to_crs = nullptr;  // EPSG:4326 (lat, lon) -> the CRS in its own axis order

  Impl(const std::string& crs, const mapping::GeoPoint& origin) : georef(crs, origin) {}
  ~Impl() {
    if (geo_to_crs) proj_destroy(geo_to_crs);
    if (ctx) proj_context_destroy(ctx);
  }
};

CrsFrame::CrsFrame(const std::string& crs, const mapping::GeoPoint& origin) {
  // "LOCAL": a mesh imported with --origin, in metres about it but in no CRS.
  if (crs.empty() || crs == "LOCAL") {
    throw CrsError("no CRS: the bundle or city is in no projected CRS (" +
                   (crs.empty() ? std::string("none named") : crs) +
                   "), so a raster cannot be georeferenced; import with --crs EPSG:N");
  }
  impl_ = std::make_unique<Impl>(crs, origin);
  impl_->ctx = proj_context_create();
  proj_context_set_enable_network(impl_->ctx, 0);
  proj_log_level(impl_->ctx, PJ_LOG_NONE);
  PJ* target = proj_create(impl_->ctx, crs.c_str());
  if (!target) throw CrsError("unknown CRS '" + crs + "'");
  PJ* horizontal = target;
  if (proj_get_type(target) == PJ_TYPE_COMPOUND_CRS) {
    horizontal = proj_crs_get_sub_crs(impl_->ctx, target, 0);
    proj_destroy(target);
  }
  const bool projected = horizontal && proj_get_type(horizontal) == PJ_TYPE_PROJECTED_CRS;
  if (projected) {
    PJ* wgs84 = proj_create(impl_->ctx, "EPSG:4326");
    impl_->geo_to_crs =
        proj_create_crs_to_crs_from_pj(impl_->ctx, wgs84, horizontal, nullptr, nullptr);
    proj_destroy(wgs84);
  }
  if (horizontal) proj_destroy(horizontal);
  if (!projected) {
    throw CrsError("CRS '" + crs +
                   "' is not a projected CRS: a GIS raster needs easting and northing in metres "
                   "(import with --crs EPSG:N)");
  }
  if (!impl_->geo_to_crs) throw CrsError("PROJ cannot convert WGS 84 to '" + crs + "'");
}

CrsFrame::~CrsFrame() = default;
CrsFrame::CrsFrame(CrsFrame&&) noexcept = default;
CrsFrame& CrsFrame::operator=(CrsFrame&&) noexcept = default;

Eigen::Vector3d CrsFrame::to_local(const Eigen::Vector3d& crs) const {
  return impl_->georef.to_local(crs);
}

Eigen::Vector3d CrsFrame::to_crs(const Eigen::Vector3d& local) const {
  const mapping::GeoPoint g = impl_->georef.local_to_geographic(local);
  const PJ_COORD r = proj_trans(impl_->geo_to_crs, PJ_FWD, proj_coord(g.lat_deg, g.lon_deg, 0, 0));
  return {r.v[0], r.v[1], g.h_m};
}

CrsRaster crs_raster_over(const CrsFrame& frame, const std::string& crs,
                          const Eigen::AlignedBox2d& local_extent, double z_m, double resolution) {
  Eigen::AlignedBox2d env;
  for (const auto corner : {Eigen::AlignedBox2d::BottomLeft, Eigen::AlignedBox2d::BottomRight,
                            Eigen::AlignedBox2d::TopLeft, Eigen::AlignedBox2d::TopRight}) {
    const Eigen::Vector2d c = local_extent.corner(corner);
    env.extend(frame.to_crs({c.x(), c.y(), z_m}).head<2>());
  }
  CrsRaster r;
  r.crs = crs;
  r.resolution_m = resolution;
  const double x0 = std::floor(env.min().x() / resolution) * resolution;
  const double y1 = std::ceil(env.max().y() / resolution) * resolution;
  r.x_min_m = x0;
  r.y_max_m = y1;
  r.cols = static_cast<std::uint32_t>(std::ceil((env.max().x() - x0) / resolution - 1e-9));
  r.rows = static_cast<std::uint32_t>(std::ceil((y1 - env.min().y()) / resolution - 1e-9));
  return r;
}

std::array<double, 16> enu_to_ecef(const mapping::GeoPoint& origin) {
  PJ_CONTEXT* ctx = proj_context_create();
  proj_context_set_enable_network(ctx, 0);
  std::ostringstream def;
  def.precision(17);
  def << "+proj=topocentric +ellps=WGS84 +lat_0=" << origin.lat_deg << " +lon_0=" << origin.lon_deg
      << " +h_0=" << origin.h_m;
  PJ* topo = proj_create(ctx, def.str().c_str());
  if (!topo) {
    proj_context_destroy(ctx);
    throw CrsError("PROJ cannot build the topocentric frame: " + def.str());
  }
  // The frame is a rotation and translation of geocentric coordinates: its origin and the
  // images of points 100 km along each axis give the matrix (as LocalFrame::transform_to).
  constexpr double kArm = 100e3;
  auto ecef = [&](double x, double y, double z) {
    const PJ_COORD r = proj_trans(topo, PJ_INV, proj_coord(x, y, z, 0));
    return Eigen::Vector3d(r.v[0], r.v[1], r.v[2]);
  };
  const Eigen::Vector3d o = ecef(0, 0, 0);
  const Eigen::Vector3d cols[3] = {(ecef(kArm, 0, 0) - o) / kArm, (ecef(0, kArm, 0) - o) / kArm,
                                   (ecef(0, 0, kArm) - o) / kArm};
  proj_destroy(topo);
  proj_context_destroy(ctx);
  std::array<double, 16> m{};
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) m[std::size_t(4 * c + r)] = cols[c][r];
  for (int r = 0; r < 3; ++r) m[std::size_t(12 + r)] = o[r];
  m[15] = 1;
  return m;
}

mapping::GltfGeoreference gltf_georeference(const std::string& crs,
                                            const mapping::GeoPoint& origin) {
  return {crs, origin, enu_to_ecef(origin)};
}

}  // namespace helio::app
