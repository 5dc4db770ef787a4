// Built against an installed Helio through find_package(helio) and helio::shadow only
// (tests/consumer/run.cmake): the sun at Berlin's solar noon, and a LocalEnvironment over a
// box imported from an OBJ file. Prints one line a check; exit code 1 when one fails.
#include "helio/mapping/bundle.hpp"
#include "helio/mapping/units.hpp"
#include "helio/shadow/local_environment.hpp"
#include "helio/shadow/sun.hpp"
#include "helio/shadow/time.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numbers>

namespace {

int failures = 0;

void check(bool ok, const char* what, double value) {
  std::printf("%s %s (%.4f)\n", ok ? "ok  " : "FAIL", what, value);
  if (!ok) ++failures;
}

}  // namespace

int main() {
  // Berlin (52.52 N, 13.405 E) at the solar noon of 2026-06-21, about 11:08 UTC: the sun is due
  // south at elevation 90 - latitude + declination (23.44 deg) = 60.92 deg (refraction adds
  // about 0.01 deg; a minute away from noon changes it by far less than 0.01 deg).
  const auto noon = helio::shadow::parse_iso8601("2026-06-21T11:08:00Z");
  const auto sun = helio::shadow::sun_position(52.52, 13.405, 40, noon);
  check(std::abs((90 - helio::rad_to_deg(sun.apparent_zenith_rad)) - 60.92) < 0.2,
        "noon elevation, deg", 90 - helio::rad_to_deg(sun.apparent_zenith_rad));
  check(std::abs(helio::rad_to_deg(sun.azimuth_rad) - 180) < 2, "noon azimuth, deg",
        helio::rad_to_deg(sun.azimuth_rad));

  // A 20 m (x) by 10 m (y) by 15 m box on the ground, the sun fixed in the south at 45 deg:
  // its shadow reaches 15 m north of the north wall (y = 10 .. 25 m at the ground).
  const auto dir = std::filesystem::temp_directory_path() / "helio_consumer_box";
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "box.obj") << "v 0 0 0\nv 20 0 0\nv 20 10 0\nv 0 10 0\n"
                                    "v 0 0 15\nv 20 0 15\nv 20 10 15\nv 0 10 15\n"
                                    "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\n"
                                    "f 4 1 5 8\n";
  helio::mapping::ImportRequest request;
  request.sources.push_back(dir / "box.obj");
  request.options.crs_override = "LOCAL";
  request.options.origin = helio::mapping::GeoPoint{52.52, 13.405, 40};
  request.voxelize.resolution_m = 1;
  auto bundle = std::make_shared<helio::mapping::CityBundle>(helio::mapping::import_city(request));
  std::filesystem::remove_all(dir);
  helio::shadow::LocalEnvironmentOptions options;
  options.fixed_sun_enu = Eigen::Vector3d(0, -1, 1).normalized();
  const helio::shadow::LocalEnvironment env(bundle, options);
  const helio::shadow::UtcTime t{0};
  check(env.occupied({10, 5, 5}), "inside the box: occupied", 1);
  check(!env.occupied({10, 5, 20}), "above the box: free", 0);
  check(!env.sunlit({10, 12, 2}, t), "2 m north of the wall, 2 m up: shaded", 0);
  check(env.sunlit({10, 30, 2}, t), "20 m north of the wall: sunlit", 1);
  return failures == 0 ? 0 : 1;
}
