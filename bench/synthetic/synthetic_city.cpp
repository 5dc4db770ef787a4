// The synthetic city generator (synthetic_city.hpp); figures and sources in
// docs/synthetic_city.md.
#include "synthetic_city.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace helio::synthetic {
namespace {

constexpr double kMmPerM = 1000.0;

// Empirical quantile functions of the 295 Berlin LoD2 buildings in assets/cities/berlin (a
// Building with its BuildingParts; bench/fit_city_statistics.cpp), at 0, 5, ..., 100 %.
// Footprint area: half the horizontal projection of the solid's triangles, m^2.
constexpr std::array<double, 21> kAreaQuantilesM2 = {
    4.8,   22.1,  53.7,  87.9,  146.4, 182.0, 208.8, 238.8,  272.9,  301.2,  332.7,
    377.3, 423.9, 491.1, 572.0, 645.5, 740.4, 846.5, 1293.8, 1957.9, 12955.1};
// Height: highest vertex minus lowest, m.
constexpr std::array<double, 21> kHeightQuantilesM = {1.5,  2.7,  3.0,  3.7,  4.7,  7.1,  9.0,
                                                      12.7, 13.5, 15.5, 16.7, 19.4, 20.3, 21.6,
                                                      22.7, 24.7, 25.9, 26.8, 30.6, 48.9, 79.2};
// Median lowest vertex of the same buildings (DHHN2016 heights), m.
constexpr double kGroundHeightM = 34.6;
// Gap to the nearest building (between bounding boxes) of the same buildings: 0 up to the 75th
// percentile (rows of adjoining houses), 3.1 m at the 90th, 27.4 m at most; used, interpolated
// linearly, as the gap between neighbouring lots in a row and between rows.
constexpr std::array<double, 4> kGapProbabilities = {0.0, 0.75, 0.90, 1.0};
constexpr std::array<double, 4> kGapQuantilesM = {0.0, 0.0, 3.1, 27.4};
// Share of lots left without a building (yards, parks, vacant land), calibrated so that a
// generated square kilometre is covered like the bundled Kreuzberg tile (22.7 % of its
// bounding box; docs/synthetic_city.md). Not a fitted statistic: the one tuned constant.
constexpr double kVacantLotProbability = 0.3;

// Assumptions, not fitted (docs/synthetic_city.md): streets between blocks, blocks' sizes.
constexpr double kStreetWidthM = 20.0;
constexpr double kBlockMinM = 150.0;
constexpr double kBlockMaxM = 250.0;
constexpr double kBlockMinUsableM = 20.0;  // A sliver of block at the city's edge stays empty.
// Footprint shapes: the longer side over the shorter, uniform; share of L-shapes; the part of
// each side an L's missing corner takes.
constexpr double kAspectMin = 1.0;
constexpr double kAspectMax = 2.5;
constexpr double kLShapeProbability = 0.3;
constexpr double kLCutMin = 0.3;
constexpr double kLCutMax = 0.6;
// Gable roofs on rectangles whose walls stay at least kMinEaveM high under a kRoofPitchDeg roof.
constexpr double kGableProbability = 0.4;
constexpr double kRoofPitchRad = 35.0 * M_PI / 180.0;
constexpr double kMinEaveM = 2.5;
constexpr int kMaxRedraws = 100;  // Footprints too large for an empty block are drawn again.

// SplitMix64 (Steele, Lea, Flood 2014, "Fast splittable pseudorandom number generators"):
// fully specified, so the same seed gives the same numbers everywhere.
class Random {
 public:
  explicit Random(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (state_ += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }  // [0, 1)
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }

 private:
  std::uint64_t state_;
};

// Inverse transform sampling of a tabulated quantile function, log-linear between entries.
double sample_log_quantiles(const std::array<double, 21>& q, double u) {
  const double pos = u * static_cast<double>(q.size() - 1);
  const auto k = std::min(static_cast<std::size_t>(pos), q.size() - 2);
  const double f = pos - static_cast<double>(k);
  return std::exp(std::log(q[k]) * (1 - f) + std::log(q[k + 1]) * f);
}

double sample_gap_m(Random& rng) {
  const double u = rng.uniform();
  for (std::size_t k = 1; k < kGapProbabilities.size(); ++k) {
    if (u < kGapProbabilities[k]) {
      const double f =
          (u - kGapProbabilities[k - 1]) / (kGapProbabilities[k] - kGapProbabilities[k - 1]);
      return kGapQuantilesM[k - 1] * (1 - f) + kGapQuantilesM[k] * f;
    }
  }
  return kGapQuantilesM.back();
}

std::int64_t to_mm(double m) { return std::llround(m * kMmPerM); }

// A building drawn but not yet placed: its bounding box and shape, in millimetres.
struct Draft {
  std::int64_t w = 0, d = 0;          // Bounding box east-west, north-south.
  std::int64_t cut_w = 0, cut_d = 0;  // L-shapes: the missing corner (0: a rectangle).
  bool cut_south_west = false;        // Which corner is missing (north-east otherwise).
  std::int64_t height = 0, eave = 0;
  Roof roof = Roof::kFlat;
};

Draft draw_building(Random& rng) {
  Draft b;
  const double area = sample_log_quantiles(kAreaQuantilesM2, rng.uniform());
  const double aspect = rng.uniform(kAspectMin, kAspectMax);
  const bool l_shape = rng.uniform() < kLShapeProbability;
  const double fw = l_shape ? rng.uniform(kLCutMin, kLCutMax) : 0.0;
  const double fd = l_shape ? rng.uniform(kLCutMin, kLCutMax) : 0.0;
  const double box = area / (1.0 - fw * fd);  // Bounding box area that leaves `area`.
  double w = std::sqrt(box * aspect), d = box / w;
  if (rng.uniform() < 0.5) std::swap(w, d);
  b.w = to_mm(w);
  b.d = to_mm(d);
  b.cut_w = to_mm(w * fw);
  b.cut_d = to_mm(d * fd);
  b.cut_south_west = rng.uniform() < 0.5;
  const double height = sample_log_quantiles(kHeightQuantilesM, rng.uniform());
  b.height = to_mm(height);
  const double rise = 0.5 * std::min(w, d) * std::tan(kRoofPitchRad);
  const bool gable = rng.uniform() < kGableProbability;
  if (gable && !l_shape && height - rise >= kMinEaveM) {
    b.roof = Roof::kGable;
    b.eave = to_mm(height - rise);
  }
  return b;
}

SyntheticBuilding place(const Draft& b, std::int64_t x, std::int64_t y, std::size_t index) {
  SyntheticBuilding out;
  char id[32];
  std::snprintf(id, sizeof id, "synth_%07zu", index);
  out.id = id;
  out.height_mm = b.height;
  out.eave_mm = b.eave;
  out.roof = b.roof;
  const std::int64_t x1 = x + b.w, y1 = y + b.d;
  if (b.cut_w == 0) {
    out.footprint = {{x, y}, {x1, y}, {x1, y1}, {x, y1}};
  } else if (b.cut_south_west) {
    out.footprint = {{x + b.cut_w, y}, {x1, y},          {x1, y1},
                     {x, y1},          {x, y + b.cut_d}, {x + b.cut_w, y + b.cut_d}};
  } else {
    out.footprint = {
        {x, y}, {x1, y}, {x1, y1 - b.cut_d}, {x1 - b.cut_w, y1 - b.cut_d}, {x1 - b.cut_w, y1},
        {x, y1}};
  }
  return out;
}

// Half-open intervals [start, end) in mm along one axis: blocks between streets.
std::vector<std::array<std::int64_t, 2>> block_intervals(Random& rng, std::int64_t extent_m) {
  std::vector<std::array<std::int64_t, 2>> out;
  const std::int64_t end = extent_m * 1000 - to_mm(kStreetWidthM / 2);
  std::int64_t start = to_mm(kStreetWidthM / 2);
  while (start < end) {
    const std::int64_t stop = std::min(end, start + to_mm(rng.uniform(kBlockMinM, kBlockMaxM)));
    if (stop - start >= to_mm(kBlockMinUsableM)) out.push_back({start, stop});
    start = stop + to_mm(kStreetWidthM);
  }
  return out;
}

// Fills one block with rows of lots from its south-west corner, west to east, starting with
// `pending` (the draft that did not fit the previous block, so that no size is favoured by
// being skipped); returns the draft that did not fit this one.
Draft fill_block(Random& rng, std::int64_t bx0, std::int64_t by0, std::int64_t bx1,
                 std::int64_t by1, Draft pending, std::vector<SyntheticBuilding>& out) {
  std::int64_t cx = bx0, ry = by0, row_depth = 0;
  for (int redraws = 0;;) {
    if (pending.w > bx1 - bx0 || pending.d > by1 - by0) {  // Turned by 90 degrees.
      std::swap(pending.w, pending.d);
      std::swap(pending.cut_w, pending.cut_d);
    }
    if (pending.w > bx1 - bx0 || pending.d > by1 - by0) {
      if (cx != bx0 || ry != by0) return pending;  // Try it in the next, empty, block.
      // Larger than this whole block. A sliver at the city's edge stays empty (redrawing there
      // would favour small buildings); a full-size block draws again, which only footprints
      // with a side over kBlockMinM (areas over about 9,000 m^2) can cause.
      const bool full_size = bx1 - bx0 >= to_mm(kBlockMinM) && by1 - by0 >= to_mm(kBlockMinM);
      if (!full_size || ++redraws > kMaxRedraws) return pending;
      pending = draw_building(rng);
      continue;
    }
    if (cx + pending.w > bx1) {  // A new row.
      ry += row_depth + to_mm(sample_gap_m(rng));
      cx = bx0;
      row_depth = 0;
    }
    if (ry + pending.d > by1) return pending;
    if (rng.uniform() >= kVacantLotProbability) out.push_back(place(pending, cx, ry, out.size()));
    cx += pending.w + to_mm(sample_gap_m(rng));
    row_depth = std::max(row_depth, pending.d);
    pending = draw_building(rng);
    redraws = 0;
  }
}

}  // namespace

std::vector<SyntheticBuilding> generate_city(const SyntheticCityOptions& options) {
  if (options.width_m <= 0 || options.depth_m <= 0) {
    throw std::invalid_argument("synthetic city: width and depth must be positive metres");
  }
  Random rng(options.seed);
  const auto columns = block_intervals(rng, options.width_m);
  const auto rows = block_intervals(rng, options.depth_m);
  std::vector<SyntheticBuilding> out;
  Draft pending = draw_building(rng);
  for (const auto& r : rows) {
    for (const auto& c : columns) pending = fill_block(rng, c[0], r[0], c[1], r[1], pending, out);
  }
  return out;
}

double footprint_area_m2(const SyntheticBuilding& building) {
  const auto& p = building.footprint;
  double twice = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const auto& a = p[i];
    const auto& b = p[(i + 1) % p.size()];
    twice += static_cast<double>(a.x) * static_cast<double>(b.y) -
             static_cast<double>(b.x) * static_cast<double>(a.y);
  }
  return 0.5 * twice / (kMmPerM * kMmPerM);
}

std::vector<SyntheticBuilding> select_part(const std::vector<SyntheticBuilding>& buildings,
                                           double x0_m, double y0_m, double x1_m, double y1_m) {
  std::vector<SyntheticBuilding> out;
  for (const auto& b : buildings) {
    const double x = static_cast<double>(b.footprint[0].x) / kMmPerM;
    const double y = static_cast<double>(b.footprint[0].y) / kMmPerM;
    if (x >= x0_m && x < x1_m && y >= y0_m && y < y1_m) out.push_back(b);
  }
  return out;
}

namespace {

using Surface = std::vector<int>;  // Vertex indices local to one building.

// The solid's vertices (x, y, z in mm) and boundary surfaces, each outward-oriented.
void solid_of(const SyntheticBuilding& b, std::int64_t ground,
              std::vector<std::array<std::int64_t, 3>>& vertices, std::vector<Surface>& surfaces) {
  const auto& f = b.footprint;
  const auto n = static_cast<int>(f.size());
  if (b.roof == Roof::kGable) {
    const std::int64_t x0 = f[0].x, y0 = f[0].y, x1 = f[2].x, y1 = f[2].y;
    const std::int64_t ze = ground + b.eave_mm, zt = ground + b.height_mm;
    vertices = {{x0, y0, ground}, {x1, y0, ground}, {x1, y1, ground}, {x0, y1, ground},
                {x0, y0, ze},     {x1, y0, ze},     {x1, y1, ze},     {x0, y1, ze}};
    if (x1 - x0 >= y1 - y0) {  // Ridge east-west, gables on the west and east walls.
      const std::int64_t ym = (y0 + y1) / 2;
      vertices.push_back({x0, ym, zt});
      vertices.push_back({x1, ym, zt});
      surfaces = {{0, 3, 2, 1},    {0, 1, 5, 4}, {2, 3, 7, 6}, {3, 0, 4, 8, 7},
                  {1, 2, 6, 9, 5}, {4, 5, 9, 8}, {6, 7, 8, 9}};
    } else {  // Ridge north-south, gables on the south and north walls.
      const std::int64_t xm = (x0 + x1) / 2;
      vertices.push_back({xm, y0, zt});
      vertices.push_back({xm, y1, zt});
      surfaces = {{0, 3, 2, 1},    {3, 0, 4, 7}, {1, 2, 6, 5}, {0, 1, 5, 8, 4},
                  {2, 3, 7, 9, 6}, {7, 4, 8, 9}, {5, 6, 9, 8}};
    }
    return;
  }
  vertices.clear();
  for (const auto& p : f) vertices.push_back({p.x, p.y, ground});
  for (const auto& p : f) vertices.push_back({p.x, p.y, ground + b.height_mm});
  Surface floor, roof;
  for (int i = n - 1; i >= 0; --i) floor.push_back(i);
  for (int i = 0; i < n; ++i) roof.push_back(n + i);
  surfaces = {floor, roof};
  for (int i = 0; i < n; ++i) {
    const int j = (i + 1) % n;
    surfaces.push_back({i, j, n + j, n + i});
  }
}

std::string metres(std::int64_t mm) {
  char text[32];
  std::snprintf(text, sizeof text, "%lld.%03lld", static_cast<long long>(mm / 1000),
                static_cast<long long>(mm % 1000));
  return text;
}

}  // namespace

void write_cityjson(const std::vector<SyntheticBuilding>& buildings,
                    const SyntheticCityOptions& options, std::ostream& out) {
  const std::int64_t ground = to_mm(kGroundHeightM);
  out << "{\"type\":\"CityJSON\",\"version\":\"2.0\",\n\"transform\":{\"scale\":[0.001,0.001,"
         "0.001],\"translate\":["
      << options.west_m << ',' << options.south_m << ",0]},\n"
      << "\"metadata\":{\"referenceSystem\":\"https://www.opengis.net/def/crs/EPSG/0/25833\","
         "\"title\":\"Helio synthetic city, seed "
      << options.seed << "\"},\n\"CityObjects\":{";
  std::vector<std::array<std::int64_t, 3>> all, vertices;
  std::vector<Surface> surfaces;
  for (std::size_t k = 0; k < buildings.size(); ++k) {
    const auto& b = buildings[k];
    solid_of(b, ground, vertices, surfaces);
    const auto base = static_cast<long long>(all.size());
    out << (k ? ",\n" : "\n") << '"' << b.id << "\":{\"type\":\"Building\",\"attributes\":{"
        << "\"measuredHeight\":" << metres(b.height_mm) << ",\"roofType\":\""
        << (b.roof == Roof::kGable ? "gable" : "flat") << "\"},\"geometry\":[{\"type\":"
        << "\"Solid\",\"lod\":\"2\",\"boundaries\":[[";
    for (std::size_t s = 0; s < surfaces.size(); ++s) {
      out << (s ? ",[[" : "[[");
      for (std::size_t i = 0; i < surfaces[s].size(); ++i) {
        out << (i ? "," : "") << base + surfaces[s][i];
      }
      out << "]]";
    }
    out << "]]}]}";
    all.insert(all.end(), vertices.begin(), vertices.end());
  }
  out << "\n},\n\"vertices\":[";
  for (std::size_t i = 0; i < all.size(); ++i) {
    out << (i ? (i % 8 ? "," : ",\n") : "\n") << '[' << all[i][0] << ',' << all[i][1] << ','
        << all[i][2] << ']';
  }
  out << "\n]}\n";
}

}  // namespace helio::synthetic
