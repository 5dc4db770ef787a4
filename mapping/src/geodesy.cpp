// Exact local frames with PROJ: topocentric conversions of geocentric WGS 84 coordinates.
#include "helio/mapping/geodesy.hpp"

#include "helio/mapping/errors.hpp"

#include <proj.h>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

namespace helio::mapping {
namespace {

/// Step along the ellipsoid normal used to take the vertical, metres. The normal is a straight
/// line in geocentric coordinates (height enters them linearly), so any step gives the same
/// direction; a long one keeps the rounding of the two conversions (~1e-9 m) below 1e-12 rad.
constexpr double kNormalStepM = 1000.0;

/// Length of the axes read off the move between two frames, metres. The pipeline passes through
/// geocentric coordinates (~6.4e6 m, rounded to ~1e-9 m), so a unit axis would carry a 1e-9 rad
/// error (5e-5 m at 50 km); a 100 km axis makes it 1e-14 rad.
constexpr double kAxisLengthM = 1e5;

std::string topocentric(const GeoPoint& o) {
  std::ostringstream os;
  os.precision(17);
  os << "+proj=topocentric +ellps=WGS84 +lat_0=" << o.lat_deg << " +lon_0=" << o.lon_deg
     << " +h_0=" << o.h_m;
  return os.str();
}

/// (lat deg, lon deg, h) -> geocentric, the input half of every geodetic pipeline.
constexpr const char* kGeodeticToCart =
    "+proj=pipeline +step +proj=axisswap +order=2,1 "
    "+step +proj=unitconvert +xy_in=deg +xy_out=rad +step +proj=cart +ellps=WGS84 ";

struct Pj {
  PJ* p = nullptr;
  ~Pj() {
    if (p) proj_destroy(p);
  }
};

struct Context {
  PJ_CONTEXT* ctx = proj_context_create();
  ~Context() {
    if (ctx) proj_context_destroy(ctx);
  }
};

}  // namespace

// Not thread-safe (PROJ objects are not): one LocalFrame per thread.
struct LocalFrame::Impl {
  Context context;       // declared first: destroyed after the operations that use it
  Pj geodetic_to_local;  // (lat, lon, h) -> this frame
  PJ* create(const std::string& definition) const {
    PJ* p = proj_create(context.ctx, definition.c_str());
    if (!p) {
      const char* why = proj_context_errno_string(context.ctx, proj_context_errno(context.ctx));
      throw CrsError("cannot build the PROJ operation '" + definition +
                     "': " + (why ? why : "unknown PROJ error"));
    }
    return p;
  }
};

LocalFrame::LocalFrame(const GeoPoint& origin) : impl_(std::make_unique<Impl>()), origin_(origin) {
  if (!std::isfinite(origin.lat_deg) || std::abs(origin.lat_deg) > 90 ||
      !std::isfinite(origin.lon_deg) || std::abs(origin.lon_deg) > 360 ||
      !std::isfinite(origin.h_m) || std::abs(origin.h_m) > 1e5) {
    std::ostringstream os;
    os << "frame origin (" << origin.lat_deg << ", " << origin.lon_deg << ", " << origin.h_m
       << ") is not a valid latitude, longitude, height";
    throw RangeError(os.str());
  }
  proj_context_set_enable_network(impl_->context.ctx, 0);
  proj_log_level(impl_->context.ctx, PJ_LOG_NONE);
  impl_->geodetic_to_local.p =
      impl_->create(std::string(kGeodeticToCart) + "+step " + topocentric(origin));
}

LocalFrame::~LocalFrame() = default;
LocalFrame::LocalFrame(LocalFrame&&) noexcept = default;
LocalFrame& LocalFrame::operator=(LocalFrame&&) noexcept = default;

GeoPoint LocalFrame::to_geodetic(const Eigen::Vector3d& local) const {
  const PJ_COORD r = proj_trans(impl_->geodetic_to_local.p, PJ_INV,
                                proj_coord(local.x(), local.y(), local.z(), 0));
  return {r.v[0], r.v[1], r.v[2]};
}

Eigen::Vector3d LocalFrame::from_geodetic(const GeoPoint& geo) const {
  const PJ_COORD r = proj_trans(impl_->geodetic_to_local.p, PJ_FWD,
                                proj_coord(geo.lat_deg, geo.lon_deg, geo.h_m, 0));
  return {r.v[0], r.v[1], r.v[2]};
}

double LocalFrame::ellipsoidal_height(const Eigen::Vector3d& local) const {
  return to_geodetic(local).h_m;
}

Eigen::Vector3d LocalFrame::up(const Eigen::Vector3d& local) const {
  GeoPoint above = to_geodetic(local);
  const Eigen::Vector3d base = from_geodetic(above);
  above.h_m += kNormalStepM;
  return (from_geodetic(above) - base).normalized();
}

double LocalFrame::local_elevation_rad(const Eigen::Vector3d& direction,
                                       const Eigen::Vector3d& local) const {
  const double s = direction.normalized().dot(up(local));
  return std::asin(std::clamp(s, -1.0, 1.0));
}

Eigen::Vector3d LocalFrame::move_to(const LocalFrame& other, const Eigen::Vector3d& local) const {
  Pj move;
  move.p = impl_->create("+proj=pipeline +step +inv " + topocentric(origin_) + " +step " +
                         topocentric(other.origin_));
  const PJ_COORD r = proj_trans(move.p, PJ_FWD, proj_coord(local.x(), local.y(), local.z(), 0));
  return {r.v[0], r.v[1], r.v[2]};
}

Eigen::Isometry3d LocalFrame::transform_to(const LocalFrame& other) const {
  // The move is affine (both steps are), so its values at the origin and along the three axes
  // give it exactly; the columns are then re-orthonormalised only against rounding.
  const Eigen::Vector3d t = move_to(other, Eigen::Vector3d::Zero());
  Eigen::Matrix3d r;
  for (int axis = 0; axis < 3; ++axis) {
    r.col(axis) = (move_to(other, kAxisLengthM * Eigen::Vector3d::Unit(axis)) - t) / kAxisLengthM;
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(r, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Isometry3d iso = Eigen::Isometry3d::Identity();
  iso.linear() = svd.matrixU() * svd.matrixV().transpose();
  iso.translation() = t;
  return iso;
}

}  // namespace helio::mapping
