// Writes a deterministic synthetic city as CityJSON (bench/synthetic/synthetic_city.hpp,
// docs/synthetic_city.md):
//
//   build/bench/helio_synthetic_city --seed 1 --size 10000 --out city.city.json
//   build/bench/helio_synthetic_city --seed 1 --size 10000 --part 0,0,2000,2000 --out part.json
//
// --size is the side of the square city in metres (--width / --depth for a rectangle);
// --part keeps the buildings of the same city whose first footprint vertex lies in
// [x0, x1) x [y0, y1) metres from its south-west corner. Prints the building count, the
// footprint area and the share of the written area the buildings cover.
#include "synthetic_city.hpp"

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>

namespace {

[[noreturn]] void usage(const char* message) {
  std::fprintf(stderr,
               "helio_synthetic_city: %s\nusage: helio_synthetic_city [--seed N] [--size M | "
               "--width M --depth M] [--west M --south M] [--part x0,y0,x1,y1] --out FILE\n",
               message);
  std::exit(2);
}

long long integer_arg(const char* text) {
  char* end = nullptr;
  const long long v = std::strtoll(text, &end, 10);
  if (end == text || *end != '\0') usage("expected a whole number");
  return v;
}

}  // namespace

int main(int argc, char** argv) {
  helio::synthetic::SyntheticCityOptions options;
  std::string out_path;
  double part[4] = {0, 0, 0, 0};
  bool has_part = false;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (a + 1 >= argc) usage(("missing value after " + arg).c_str());
    const char* value = argv[++a];
    if (arg == "--seed") {
      options.seed = static_cast<std::uint64_t>(integer_arg(value));
    } else if (arg == "--size") {
      options.width_m = options.depth_m = integer_arg(value);
    } else if (arg == "--width") {
      options.width_m = integer_arg(value);
    } else if (arg == "--depth") {
      options.depth_m = integer_arg(value);
    } else if (arg == "--west") {
      options.west_m = integer_arg(value);
    } else if (arg == "--south") {
      options.south_m = integer_arg(value);
    } else if (arg == "--part") {
      if (std::sscanf(value, "%lf,%lf,%lf,%lf", &part[0], &part[1], &part[2], &part[3]) != 4 ||
          part[2] <= part[0] || part[3] <= part[1]) {
        usage("--part takes x0,y0,x1,y1 with x1 > x0, y1 > y0");
      }
      has_part = true;
    } else if (arg == "--out") {
      out_path = value;
    } else {
      usage(("unknown option " + arg).c_str());
    }
  }
  if (out_path.empty()) usage("--out is required");
  auto buildings = helio::synthetic::generate_city(options);
  double area_m2 = static_cast<double>(options.width_m) * static_cast<double>(options.depth_m);
  if (has_part) {
    buildings = helio::synthetic::select_part(buildings, part[0], part[1], part[2], part[3]);
    area_m2 = (part[2] - part[0]) * (part[3] - part[1]);
  }
  std::ofstream out(out_path, std::ios::binary);
  helio::synthetic::write_cityjson(buildings, options, out);
  out.close();
  if (!out) usage(("cannot write " + out_path).c_str());
  double footprint_m2 = 0;
  for (const auto& b : buildings) footprint_m2 += helio::synthetic::footprint_area_m2(b);
  std::printf("%zu buildings, footprint %.0f m^2, coverage %.3f of %.2f km^2 -> %s\n",
              buildings.size(), footprint_m2, footprint_m2 / area_m2, area_m2 / 1e6,
              out_path.c_str());
  return 0;
}
