// Georeferencing with PROJ: source CRS -> geographic (lat, lon) -> topocentric ENU.
#include "helio/mapping/georeference.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/mapping/units.hpp"

#include <proj.h>

#include <cmath>
#include <limits>
#include <sstream>

namespace helio::mapping {
namespace {

constexpr const char* kLocalCrs = "LOCAL";

std::string proj_error(PJ_CONTEXT* ctx) {
  const int code = proj_context_errno(ctx);
  const char* text = proj_context_errno_string(ctx, code);
  return text ? text : "unknown PROJ error";
}

bool finite3(const Eigen::Vector3d& v) { return v.allFinite(); }

}  // namespace

struct Georeference::Impl {
  PJ_CONTEXT* ctx = nullptr;
  PJ* source_to_geo = nullptr;  // horizontal source CRS -> EPSG:4326 (lat, lon), z passes
  PJ* geo_to_local = nullptr;   // (lat, lon, h) degrees -> topocentric ENU metres
  bool local = false;           // source is already local ENU (assimp mesh with --origin)

  ~Impl() {
    if (source_to_geo) proj_destroy(source_to_geo);
    if (geo_to_local) proj_destroy(geo_to_local);
    if (ctx) proj_context_destroy(ctx);
  }
};

Georeference::Georeference(const std::string& source_crs, const GeoPoint& origin)
    : impl_(std::make_unique<Impl>()), source_crs_(source_crs), origin_(origin) {
  if (!std::isfinite(origin.lat_deg) || std::abs(origin.lat_deg) > 90 ||
      !std::isfinite(origin.lon_deg) || std::abs(origin.lon_deg) > 360 ||
      !std::isfinite(origin.h_m) || std::abs(origin.h_m) > 1e5) {
    std::ostringstream os;
    os << "origin (" << origin.lat_deg << ", " << origin.lon_deg << ", " << origin.h_m
       << ") is not a valid latitude, longitude, height";
    throw RangeError(os.str());
  }
  impl_->ctx = proj_context_create();
  // Never reach for network grids; the machine is offline and results must be reproducible.
  proj_context_set_enable_network(impl_->ctx, 0);
  proj_log_level(impl_->ctx, PJ_LOG_NONE);

  if (source_crs == kLocalCrs) {
    impl_->local = true;
  } else {
    PJ* src = proj_create(impl_->ctx, source_crs.c_str());
    if (!src) {
      throw CrsError("unknown CRS '" + source_crs + "': " + proj_error(impl_->ctx));
    }
    // Heights are carried through: transform the horizontal component only (a compound
    // CRS such as EPSG:7415 or EPSG:6697 would otherwise ask for geoid grids we lack).
    PJ* horizontal = src;
    if (proj_get_type(src) == PJ_TYPE_COMPOUND_CRS) {
      horizontal = proj_crs_get_sub_crs(impl_->ctx, src, 0);
      proj_destroy(src);
      if (!horizontal) throw CrsError("CRS '" + source_crs + "' has no horizontal component");
    }
    const PJ_TYPE type = proj_get_type(horizontal);
    const bool usable = type == PJ_TYPE_PROJECTED_CRS || type == PJ_TYPE_GEOGRAPHIC_2D_CRS ||
                        type == PJ_TYPE_GEOGRAPHIC_3D_CRS;
    if (!usable) {
      proj_destroy(horizontal);
      throw CrsError("CRS '" + source_crs +
                     "' is neither projected nor geographic; give --crs EPSG:N");
    }
    PJ* wgs84 = proj_create(impl_->ctx, "EPSG:4326");
    impl_->source_to_geo =
        proj_create_crs_to_crs_from_pj(impl_->ctx, horizontal, wgs84, nullptr, nullptr);
    proj_destroy(wgs84);
    if (!impl_->source_to_geo) {
      proj_destroy(horizontal);
      throw CrsError("no transformation from '" + source_crs +
                     "' to WGS 84: " + proj_error(impl_->ctx));
    }
    if (type == PJ_TYPE_PROJECTED_CRS) {
      // Meridian convergence at the origin, reported in the metadata: the angle between
      // grid north and true north that the local frame removes.
      PJ_COORD lp = proj_coord(deg_to_rad(origin.lon_deg), deg_to_rad(origin.lat_deg), 0, 0);
      PJ_FACTORS f = proj_factors(horizontal, lp);
      if (proj_errno(horizontal) == 0 && std::isfinite(f.meridian_convergence)) {
        convergence_rad_ = f.meridian_convergence;
      }
      proj_errno_reset(horizontal);
    }
    proj_destroy(horizontal);
  }

  std::ostringstream pipeline;
  pipeline.precision(17);
  pipeline << "+proj=pipeline +step +proj=axisswap +order=2,1 "
           << "+step +proj=unitconvert +xy_in=deg +xy_out=rad "
           << "+step +proj=cart +ellps=WGS84 "
           << "+step +proj=topocentric +ellps=WGS84 +lat_0=" << origin.lat_deg
           << " +lon_0=" << origin.lon_deg << " +h_0=" << origin.h_m;
  impl_->geo_to_local = proj_create(impl_->ctx, pipeline.str().c_str());
  if (!impl_->geo_to_local) {
    throw CrsError("cannot build the local frame: " + proj_error(impl_->ctx));
  }
}

Georeference::~Georeference() = default;
Georeference::Georeference(Georeference&&) noexcept = default;
Georeference& Georeference::operator=(Georeference&&) noexcept = default;

GeoPoint Georeference::to_geographic(const Eigen::Vector3d& source) const {
  if (impl_->local) return local_to_geographic(source);
  PJ_COORD c = proj_coord(source.x(), source.y(), 0, 0);
  PJ_COORD r = proj_trans(impl_->source_to_geo, PJ_FWD, c);
  if (!std::isfinite(r.v[0]) || !std::isfinite(r.v[1])) {
    std::ostringstream os;
    os.precision(12);
    os << "coordinates (" << source.x() << ", " << source.y() << ") lie outside the domain of "
       << source_crs_ << "; is the CRS right?";
    throw CrsError(os.str());
  }
  return GeoPoint{r.v[0], r.v[1], source.z()};
}

Eigen::Vector3d Georeference::geographic_to_local(const GeoPoint& geo) const {
  PJ_COORD c = proj_coord(geo.lat_deg, geo.lon_deg, geo.h_m, 0);
  PJ_COORD r = proj_trans(impl_->geo_to_local, PJ_FWD, c);
  return {r.v[0], r.v[1], r.v[2]};
}

Eigen::Vector3d Georeference::to_local(const Eigen::Vector3d& source) const {
  if (impl_->local) return source;
  return geographic_to_local(to_geographic(source));
}

GeoPoint Georeference::local_to_geographic(const Eigen::Vector3d& local) const {
  PJ_COORD c = proj_coord(local.x(), local.y(), local.z(), 0);
  PJ_COORD r = proj_trans(impl_->geo_to_local, PJ_INV, c);
  return GeoPoint{r.v[0], r.v[1], r.v[2]};
}

GeoPoint default_origin(const SourceModel& model, const std::string& crs) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (const auto& b : model.buildings) {
    for (const auto& v : b.vertices) {
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
  }
  if (!finite3(lo) || !finite3(hi)) throw InputError("model has no vertices");
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  if (crs == kLocalCrs) throw CrsError("a local mesh needs --origin lat,lon[,h]");
  // The ground is the lowest vertex; the origin's height is there so that local z >= 0.
  Georeference probe(crs, GeoPoint{0, 0, 0});
  GeoPoint geo = probe.to_geographic(centre);
  geo.h_m = lo.z();
  return geo;
}

void check_source_coordinates(const SourceModel& model, const std::string& crs,
                              const std::string& file_name) {
  // Geographic CRSs (by name, before PROJ): bounds in degrees; otherwise metres within 1e8.
  bool geographic = crs == "OGC:CRS84";
  bool lat_first = false;
  if (!geographic && crs != kLocalCrs) {
    PJ_CONTEXT* ctx = proj_context_create();
    proj_log_level(ctx, PJ_LOG_NONE);
    PJ* p = proj_create(ctx, crs.c_str());
    if (!p) {
      std::string msg = proj_error(ctx);
      proj_context_destroy(ctx);
      throw CrsError(file_name + ": unknown CRS '" + crs + "': " + msg);
    }
    PJ* h = p;
    if (proj_get_type(p) == PJ_TYPE_COMPOUND_CRS) h = proj_crs_get_sub_crs(ctx, p, 0);
    const PJ_TYPE t = h ? proj_get_type(h) : PJ_TYPE_UNKNOWN;
    geographic = t == PJ_TYPE_GEOGRAPHIC_2D_CRS || t == PJ_TYPE_GEOGRAPHIC_3D_CRS;
    if (geographic) {
      PJ* cs = proj_crs_get_coordinate_system(ctx, h);
      const char* dir = nullptr;
      if (cs && proj_cs_get_axis_info(ctx, cs, 0, nullptr, nullptr, &dir, nullptr, nullptr, nullptr,
                                      nullptr)) {
        lat_first = dir && std::string(dir) == "north";
      }
      if (cs) proj_destroy(cs);
    }
    if (h != p) proj_destroy(h);
    proj_destroy(p);
    proj_context_destroy(ctx);
  }
  for (const auto& b : model.buildings) {
    for (std::size_t i = 0; i < b.vertices.size(); ++i) {
      const auto& v = b.vertices[i];
      auto fail = [&](const std::string& why) {
        std::ostringstream os;
        os.precision(12);
        os << file_name << ": building '" << b.id << "' vertex " << i << " (" << v.x() << ", "
           << v.y() << ", " << v.z() << ") " << why;
        throw RangeError(os.str());
      };
      if (!v.allFinite()) fail("is not a finite number");
      if (std::abs(v.z()) > 1e5) fail("has an absurd height (more than 100 km)");
      if (geographic) {
        const double lat = lat_first ? v.x() : v.y();
        const double lon = lat_first ? v.y() : v.x();
        if (std::abs(lat) > 90 || std::abs(lon) > 360) {
          fail("is not a latitude/longitude although the CRS " + crs +
               " is geographic; wrong CRS?");
        }
      } else if (std::abs(v.x()) > 1e8 || std::abs(v.y()) > 1e8) {
        fail("has an absurd magnitude for a CRS in metres");
      }
    }
  }
}

}  // namespace helio::mapping
