// The Environment's batch defaults: loops over the single queries.
#include "helio/shadow/environment.hpp"

namespace helio::shadow {

const char* to_string(Occupancy o) {
  switch (o) {
    case Occupancy::free:
      return "free";
    case Occupancy::occupied:
      return "occupied";
    case Occupancy::unknown:
      return "unknown";
  }
  return "unknown";
}

std::vector<Occupancy> Environment::occupancy_batch(
    const std::vector<Eigen::Vector3d>& points) const {
  std::vector<Occupancy> out;
  out.reserve(points.size());
  for (const auto& p : points) out.push_back(occupancy(p));
  return out;
}

std::vector<bool> Environment::occupied_batch(const std::vector<Eigen::Vector3d>& points) const {
  const std::vector<Occupancy> states = occupancy_batch(points);
  std::vector<bool> out;
  out.reserve(states.size());
  for (const Occupancy o : states) out.push_back(o != Occupancy::free);
  return out;
}

std::vector<double> Environment::clearance_batch(const std::vector<Eigen::Vector3d>& points) const {
  std::vector<double> out;
  out.reserve(points.size());
  for (const auto& p : points) out.push_back(clearance(p));
  return out;
}

std::vector<bool> Environment::sunlit_batch(const std::vector<Eigen::Vector3d>& points,
                                            UtcTime t) const {
  std::vector<bool> out;
  out.reserve(points.size());
  for (const auto& p : points) out.push_back(sunlit(p, t));
  return out;
}

std::vector<double> Environment::solar_power_batch(const std::vector<Pose>& poses,
                                                   UtcTime t) const {
  std::vector<double> out;
  out.reserve(poses.size());
  for (const auto& pose : poses) out.push_back(solar_power(pose, t));
  return out;
}

std::vector<SunPosition> Environment::sun_batch(const std::vector<UtcTime>& times) const {
  std::vector<SunPosition> out;
  out.reserve(times.size());
  for (const UtcTime t : times) out.push_back(sun(t));
  return out;
}

}  // namespace helio::shadow
