// Geodesy across a 50 km city: heights above the ellipsoid, the true vertical, the sun's local
// elevation and moves between tile frames, at the far corners, against PROJ (the corners'
// geodetic coordinates from EPSG:25833) and ERFA (an independent geocentric conversion).
#include "helio/mapping/errors.hpp"
#include "helio/mapping/geodesy.hpp"

#include <erfa.h>
#include <erfam.h>
#include <gtest/gtest.h>
#include <proj.h>

#include <algorithm>
#include <array>
#include <cmath>

namespace {

using helio::mapping::GeoPoint;
using helio::mapping::LocalFrame;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kHalfCityM = 25000.0;  // a city 50 km across
constexpr double kCentreE = 391000.0;   // Berlin, EPSG:25833
constexpr double kCentreN = 5818000.0;
constexpr double kHeightToleranceM = 0.1;  // issue 13
constexpr double kVerticalToleranceDeg = 0.005;
constexpr double kMoveToleranceM = 1e-6;

/// EPSG:25833 easting, northing to geodetic (lat, lon) through PROJ's own CRS database.
GeoPoint utm33_to_geodetic(double e, double n, double h) {
  PJ_CONTEXT* ctx = proj_context_create();
  PJ* p = proj_create_crs_to_crs(ctx, "EPSG:25833", "EPSG:4326", nullptr);
  const PJ_COORD r = proj_trans(p, PJ_FWD, proj_coord(e, n, 0, 0));
  proj_destroy(p);
  proj_context_destroy(ctx);
  return {r.v[0], r.v[1], h};  // EPSG:4326 is latitude first
}

/// The frame's axes and origin in geocentric coordinates, from ERFA (independent of PROJ).
struct ErfaFrame {
  Eigen::Vector3d origin, east, north, up;
  explicit ErfaFrame(const GeoPoint& o) {
    std::array<double, 3> xyz{};
    eraGd2gc(ERFA_WGS84, o.lon_deg * kDeg, o.lat_deg * kDeg, o.h_m, xyz.data());
    origin = {xyz[0], xyz[1], xyz[2]};
    const double la = o.lat_deg * kDeg, lo = o.lon_deg * kDeg;
    east = {-std::sin(lo), std::cos(lo), 0};
    north = {-std::sin(la) * std::cos(lo), -std::sin(la) * std::sin(lo), std::cos(la)};
    up = {std::cos(la) * std::cos(lo), std::cos(la) * std::sin(lo), std::sin(la)};
  }
  Eigen::Vector3d to_ecef(const Eigen::Vector3d& l) const {
    return origin + l.x() * east + l.y() * north + l.z() * up;
  }
  Eigen::Vector3d from_ecef(const Eigen::Vector3d& x) const {
    const Eigen::Vector3d d = x - origin;
    return {d.dot(east), d.dot(north), d.dot(up)};
  }
  Eigen::Vector3d direction_from_ecef(const Eigen::Vector3d& d) const {
    return {d.dot(east), d.dot(north), d.dot(up)};
  }
};

/// ERFA's geodetic coordinates of a geocentric point: (lat deg, lon deg, h).
GeoPoint erfa_geodetic(const Eigen::Vector3d& x) {
  std::array<double, 3> xyz{x.x(), x.y(), x.z()};
  double lon = 0, lat = 0, h = 0;
  eraGc2gd(ERFA_WGS84, xyz.data(), &lon, &lat, &h);
  return {lat / kDeg, lon / kDeg, h};
}

/// The unit normal of the ellipsoid at a geodetic point, geocentric.
Eigen::Vector3d ellipsoid_normal(const GeoPoint& g) {
  const double la = g.lat_deg * kDeg, lo = g.lon_deg * kDeg;
  return {std::cos(la) * std::cos(lo), std::cos(la) * std::sin(lo), std::sin(la)};
}

double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) / kDeg;
}

class CityGeodesy : public ::testing::Test {
 protected:
  const GeoPoint centre_ = utm33_to_geodetic(kCentreE, kCentreN, 35.0);
  const std::array<GeoPoint, 4> corners_ = {
      utm33_to_geodetic(kCentreE - kHalfCityM, kCentreN - kHalfCityM, 40.0),
      utm33_to_geodetic(kCentreE + kHalfCityM, kCentreN - kHalfCityM, 40.0),
      utm33_to_geodetic(kCentreE - kHalfCityM, kCentreN + kHalfCityM, 40.0),
      utm33_to_geodetic(kCentreE + kHalfCityM, kCentreN + kHalfCityM, 40.0)};
};

TEST_F(CityGeodesy, HeightsAboveTheEllipsoidAtTheCornersOfA50KmCity) {
  const LocalFrame frame(centre_);
  const ErfaFrame truth(centre_);
  for (const auto& c : corners_) {
    const Eigen::Vector3d p = frame.from_geodetic(c);
    // The frame's coordinates name the geocentric point ERFA puts at (lat, lon, 40 m).
    const GeoPoint g = erfa_geodetic(truth.to_ecef(p));
    EXPECT_NEAR(g.h_m, c.h_m, kHeightToleranceM);
    EXPECT_NEAR(g.lat_deg, c.lat_deg, 1e-9);
    EXPECT_NEAR(g.lon_deg, c.lon_deg, 1e-9);
    EXPECT_NEAR(frame.ellipsoidal_height(p), c.h_m, kHeightToleranceM);
    // The tangent plane's z is no height there: the ground lies ~98 m below it.
    EXPECT_GT(std::abs(p.z() + centre_.h_m - c.h_m), 50.0);
    const GeoPoint back = frame.to_geodetic(p);
    EXPECT_NEAR(back.lat_deg, c.lat_deg, 1e-9);
    EXPECT_NEAR(back.lon_deg, c.lon_deg, 1e-9);
  }
}

TEST_F(CityGeodesy, TrueVerticalAndSunElevationAtTheCorners) {
  const LocalFrame frame(centre_);
  const ErfaFrame truth(centre_);
  constexpr double kSunElevationDeg = 10.0;
  for (const auto& c : corners_) {
    const Eigen::Vector3d p = frame.from_geodetic(c);
    const GeoPoint g = erfa_geodetic(truth.to_ecef(p));
    const Eigen::Vector3d up_true = truth.direction_from_ecef(ellipsoid_normal(g));
    EXPECT_LT(angle_deg(frame.up(p), up_true), kVerticalToleranceDeg);
    EXPECT_GT(angle_deg(Eigen::Vector3d::UnitZ(), up_true), 0.2);  // the tangent plane's tilt
    // A sun 10 degrees above the corner's true horizon, due north of it.
    const ErfaFrame at_corner(g);
    const Eigen::Vector3d sun_ecef = std::cos(kSunElevationDeg * kDeg) * at_corner.north +
                                     std::sin(kSunElevationDeg * kDeg) * at_corner.up;
    const Eigen::Vector3d sun = truth.direction_from_ecef(sun_ecef);
    EXPECT_NEAR(frame.local_elevation_rad(sun, p) / kDeg, kSunElevationDeg, kVerticalToleranceDeg);
    EXPECT_GT(std::abs(std::asin(sun.z()) / kDeg - kSunElevationDeg), 0.1);
  }
}

TEST_F(CityGeodesy, GeometryMovesExactlyBetweenTheFramesOfTwoFarTiles) {
  const LocalFrame a(corners_[0]), b(corners_[3]);
  const ErfaFrame ta(corners_[0]), tb(corners_[3]);
  const Eigen::Isometry3d ab = a.transform_to(b), ba = b.transform_to(a);
  EXPECT_NEAR((ab.linear().transpose() * ab.linear() - Eigen::Matrix3d::Identity()).norm(), 0,
              1e-12);
  EXPECT_NEAR(ab.linear().determinant(), 1.0, 1e-12);
  for (const Eigen::Vector3d q : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(312.5, -187.25, 80),
                                  Eigen::Vector3d(-480, 495, 113), Eigen::Vector3d(7, 3, -2)}) {
    const Eigen::Vector3d expected = tb.from_ecef(ta.to_ecef(q));  // ERFA's frames
    EXPECT_LT((ab * q - expected).norm(), kMoveToleranceM);
    EXPECT_LT((a.move_to(b, q) - expected).norm(), kMoveToleranceM);
    EXPECT_LT((ba * (ab * q) - q).norm(), 1e-9);
  }
  // Distances are kept exactly: a building moved whole is the same building.
  const Eigen::Vector3d p(10, 20, 30), q(-40, 5, 90);
  EXPECT_NEAR(((ab * p) - (ab * q)).norm(), (p - q).norm(), 1e-9);
}

TEST_F(CityGeodesy, InsideA500mTileTheTangentPlaneAloneStaysWithinTheRequirement) {
  // docs/city.md: a tile's own frame read as "z is height, (0, 0, 1) is up" errs by at most
  // 0.01 m and 0.0032 degrees at the corners of a 500 m tile, and by 0.04 m and 0.0064 degrees
  // (more than the 0.005 asked) at those of a 1 km tile. ERFA gives the truth.
  const GeoPoint centre = corners_[3];
  const ErfaFrame truth(centre);
  for (const double half : {250.0, 500.0}) {
    double worst_h = 0, worst_up = 0;
    for (const double sx : {-1.0, 1.0})
      for (const double sy : {-1.0, 1.0}) {
        const Eigen::Vector3d p(sx * half, sy * half, 0.0);
        const GeoPoint g = erfa_geodetic(truth.to_ecef(p));
        worst_h = std::max(worst_h, std::abs(g.h_m - (centre.h_m + p.z())));
        worst_up = std::max(worst_up, angle_deg(Eigen::Vector3d::UnitZ(),
                                                truth.direction_from_ecef(ellipsoid_normal(g))));
      }
    if (half == 250.0) {
      EXPECT_LT(worst_h, 0.01);
      EXPECT_LT(worst_up, 0.0032);
    } else {
      EXPECT_LT(worst_h, 0.04);
      EXPECT_GT(worst_up, kVerticalToleranceDeg);
      EXPECT_LT(worst_up, 0.0064);
    }
  }
}

TEST(LocalFrame, RefusesAnOriginThatIsNoGeodeticPoint) {
  EXPECT_THROW(LocalFrame(GeoPoint{95, 13, 0}), helio::RangeError);
  EXPECT_THROW(LocalFrame(GeoPoint{52, NAN, 0}), helio::RangeError);
}

}  // namespace
