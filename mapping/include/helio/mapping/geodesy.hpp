// Geodesy that holds across a city: exact local frames, the true vertical and the ellipsoidal
// height anywhere, and exact moves between the frames of two tiles (docs/city.md, "Geodesy").
//
// A LocalFrame is PROJ's topocentric conversion about an origin: an exact Cartesian frame
// (x east, y true north, z up at the origin), a rotation and translation of geocentric
// (ECEF) coordinates. What a tangent plane gets wrong away from its origin is everything
// measured from the ground and the vertical; this class answers those exactly through PROJ
// at any point of the frame instead of reading them off the frame's z axis.
#pragma once

#include "helio/mapping/city_model.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <memory>

namespace helio::mapping {

class LocalFrame {
 public:
  /// Throws RangeError for an origin that is not a latitude, longitude, height; CrsError
  /// when PROJ cannot build the conversion.
  explicit LocalFrame(const GeoPoint& origin);
  ~LocalFrame();
  LocalFrame(LocalFrame&&) noexcept;
  LocalFrame& operator=(LocalFrame&&) noexcept;
  LocalFrame(const LocalFrame&) = delete;
  LocalFrame& operator=(const LocalFrame&) = delete;

  const GeoPoint& origin() const { return origin_; }

  /// Geodetic (WGS 84 ellipsoid) latitude, longitude (degrees) and height above the
  /// ellipsoid (metres) of a point of this frame.
  GeoPoint to_geodetic(const Eigen::Vector3d& local) const;
  /// A geodetic point in this frame's metres.
  Eigen::Vector3d from_geodetic(const GeoPoint& geo) const;

  /// Height above the ellipsoid of a point of this frame (not its z, which is the height
  /// above the origin's tangent plane: 98 m apart at the corner of a 50 km city).
  double ellipsoidal_height(const Eigen::Vector3d& local) const;
  /// The true local vertical (ellipsoid normal, pointing up) at a point, as a unit vector
  /// in this frame's axes. It is the direction in which the ellipsoidal height grows, taken
  /// as the difference of two exact conversions one kilometre apart along the normal.
  Eigen::Vector3d up(const Eigen::Vector3d& local) const;
  /// Elevation above the local horizon at `local` of a direction given in this frame's axes
  /// (e.g. the sun's, which is one vector over a whole city: parallax is below 2e-7 rad),
  /// radians.
  double local_elevation_rad(const Eigen::Vector3d& direction, const Eigen::Vector3d& local) const;

  /// The rigid transform taking coordinates of this frame to those of `other` (both are
  /// rotations and translations of geocentric coordinates, so the composition is exactly
  /// rigid): PROJ's inverse topocentric of this frame then topocentric of the other,
  /// evaluated at the origin and 100 km along each axis.
  Eigen::Isometry3d transform_to(const LocalFrame& other) const;
  /// Same move point by point through PROJ's pipeline (the reference for transform_to).
  Eigen::Vector3d move_to(const LocalFrame& other, const Eigen::Vector3d& local) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  GeoPoint origin_;
};

}  // namespace helio::mapping
