// Deterministic voxel maps the size of the MovingAI 3D benchmark's Warframe maps (896 x 390 x
// 255 cells), for bench/bench_bigmap.cpp and tests/app/test_big_map.cpp: the same generator at
// any size. Integer hashing only (no <random> distributions), so the maps are the same on
// every platform.
#pragma once

#include "helio/app/quick_map.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>

namespace helio::test {

enum class BigMapKind { City, Cave };

/// SplitMix64 (Steele, Lea & Flood 2014): the generator's only source of randomness.
inline std::uint64_t splitmix64(std::uint64_t& state) {
  std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
/// Uniform integer in [lo, hi].
inline int rand_int(std::uint64_t& state, int lo, int hi) {
  return lo + int(splitmix64(state) % std::uint64_t(hi - lo + 1));
}

/// City: the ground layer (z = 0) solid and boxes standing on it (footprints 4 .. 1/15 of the
/// map's width, heights up to 80 % of its height), about 22 % of the footprint covered.
/// Cave: solid where smooth value noise (a 24-cell lattice of random values, trilinear) is
/// above a threshold, about 40 % of the cells, plus solid floor and ceiling.
inline std::shared_ptr<app::VoxelGridEnvironment> make_big_map(BigMapKind kind, int nx, int ny,
                                                               int nz, std::uint64_t seed) {
  const std::size_t n = std::size_t(nx) * std::size_t(ny) * std::size_t(nz);
  app::VoxelGridEnvironment::Packed bits;
  bits.words.assign((n + 63) / 64, 0);
  auto set = [&](int x, int y, int z) {
    const std::size_t c =
        (std::size_t(z) * std::size_t(ny) + std::size_t(y)) * std::size_t(nx) + std::size_t(x);
    bits.words[c >> 6] |= std::uint64_t{1} << (c & 63);
  };
  std::uint64_t st = seed;
  if (kind == BigMapKind::City) {
    for (int y = 0; y < ny; ++y)
      for (int x = 0; x < nx; ++x) set(x, y, 0);
    const int wmax = std::max(4, nx / 15);
    const double mean_area = (4 + wmax) / 2.0 * (4 + wmax) / 2.0;
    const int boxes = int(0.22 * double(nx) * double(ny) / mean_area);
    for (int b = 0; b < boxes; ++b) {
      const int w = rand_int(st, 4, wmax), d = rand_int(st, 4, wmax);
      const int x0 = rand_int(st, 0, std::max(0, nx - w)),
                y0 = rand_int(st, 0, std::max(0, ny - d));
      const int h = rand_int(st, 2, std::max(2, int(0.8 * nz)));
      for (int z = 1; z < std::min(h, nz); ++z)
        for (int y = y0; y < std::min(y0 + d, ny); ++y)
          for (int x = x0; x < std::min(x0 + w, nx); ++x) set(x, y, z);
    }
  } else {
    constexpr int S = 24;  // noise lattice spacing, cells
    const int gx = nx / S + 2, gy = ny / S + 2, gz = nz / S + 2;
    std::vector<float> g(std::size_t(gx) * gy * gz);
    for (auto& v : g) v = float(splitmix64(st) >> 40) / float(1 << 24);
    auto at = [&](int i, int j, int k) { return g[(std::size_t(k) * gy + j) * gx + i]; };
    for (int z = 0; z < nz; ++z)
      for (int y = 0; y < ny; ++y)
        for (int x = 0; x < nx; ++x) {
          if (z == 0 || z == nz - 1) {
            set(x, y, z);
            continue;
          }
          const int i = x / S, j = y / S, k = z / S;
          const float fx = float(x % S) / S, fy = float(y % S) / S, fz = float(z % S) / S;
          auto lerp = [](float a, float b, float t) { return a + (b - a) * t; };
          const float c00 = lerp(at(i, j, k), at(i + 1, j, k), fx);
          const float c10 = lerp(at(i, j + 1, k), at(i + 1, j + 1, k), fx);
          const float c01 = lerp(at(i, j, k + 1), at(i + 1, j, k + 1), fx);
          const float c11 = lerp(at(i, j + 1, k + 1), at(i + 1, j + 1, k + 1), fx);
          const float v = lerp(lerp(c00, c10, fy), lerp(c01, c11, fy), fz);
          if (v > 0.55f) set(x, y, z);
        }
  }
  return std::make_shared<app::VoxelGridEnvironment>(nx, ny, nz, std::move(bits));
}

}  // namespace helio::test
