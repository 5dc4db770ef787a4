// CityEnvironment: routing CRS points to tiles, the fitted CRS -> tile conversion, and the
// bounded, least-recently-used set of open tiles (city_environment.hpp, docs/world.md).
#include "helio/app/city_environment.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/mapping/files.hpp"
#include "helio/mapping/georeference.hpp"
#include "helio/mapping/occupancy.hpp"
#include "helio/shadow/atlas.hpp"
#include "helio/shadow/local_environment.hpp"

#include <proj.h>
#include <Eigen/QR>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <sstream>
#include <utility>

namespace helio::app {
namespace fs = std::filesystem;

namespace {

/// Samples per axis of the fit's grid and of the check's (offset) grid over a tile.
constexpr int kFitSamples = 7;
constexpr int kCheckSamples = 6;
constexpr double kFitHeightsRel[] = {kConversionMinHeightM, 0.0, 300.0, kConversionMaxHeightM};
constexpr double kCheckHeightsRel[] = {-50.0, 40.0, 700.0};
constexpr std::size_t kNoTile = std::numeric_limits<std::size_t>::max();

Eigen::Matrix<double, 9, 1> basis(double u, double v, double h) {
  Eigen::Matrix<double, 9, 1> b;
  b << 1.0, u, v, u * u, u * v, v * v, h, h * u, h * v;
  return b;
}

long long cell_key(long long i, long long j) { return (i << 32) ^ (j & 0xffffffffLL); }

}  // namespace

TileConversion::TileConversion(const std::string& crs, const mapping::CityTile& tile)
    : centre_(tile.bounds.center()), h0_(tile.origin.h_m) {
  const mapping::Georeference proj(crs, tile.origin);
  const Eigen::Vector2d lo = tile.bounds.min().array() - kConversionBorderM;
  const Eigen::Vector2d size = tile.bounds.sizes().array() + 2 * kConversionBorderM;
  auto sample = [&](int n, int i, bool offset) {
    const double f = offset ? (i + 0.5) / n : static_cast<double>(i) / (n - 1);
    return f;
  };
  constexpr int kRows = kFitSamples * kFitSamples * 4;
  Eigen::Matrix<double, kRows, 9> a;
  Eigen::Matrix<double, kRows, 3> y;
  int row = 0;
  for (int i = 0; i < kFitSamples; ++i)
    for (int j = 0; j < kFitSamples; ++j)
      for (const double h : kFitHeightsRel) {
        const Eigen::Vector3d p(lo.x() + sample(kFitSamples, i, false) * size.x(),
                                lo.y() + sample(kFitSamples, j, false) * size.y(), h0_ + h);
        a.row(row) = basis(p.x() - centre_.x(), p.y() - centre_.y(), h).transpose();
        y.row(row) = proj.to_local(p).transpose();
        ++row;
      }
  const Eigen::Matrix<double, 9, 3> coeff = a.colPivHouseholderQr().solve(y);
  for (int k = 0; k < 3; ++k)
    for (int j = 0; j < 9; ++j) c_[k][j] = coeff(j, k);
  for (int i = 0; i < kCheckSamples; ++i)
    for (int j = 0; j < kCheckSamples; ++j)
      for (const double h : kCheckHeightsRel) {
        const Eigen::Vector3d p(lo.x() + sample(kCheckSamples, i, true) * size.x(),
                                lo.y() + sample(kCheckSamples, j, true) * size.y(), h0_ + h);
        checked_error_m_ = std::max(checked_error_m_, (to_tile(p) - proj.to_local(p)).norm());
      }
  if (!(checked_error_m_ <= kMaxConversionErrorM))
    throw CrsError("tile " + tile.id + ": CRS -> tile conversion is " +
                   std::to_string(checked_error_m_) + " m from PROJ's (limit 0.001 m)");
}

/// One atlas unit's LocalEnvironment and the times it answers: its first slot - step/2 to its
/// last slot + step/2 (the atlas's own time rule).
struct TileUnit {
  double t0 = 0, t1 = 0;  // unix seconds
  std::shared_ptr<const shadow::LocalEnvironment> env;
};

struct CityEnvironment::OpenTile {
  std::shared_ptr<const mapping::CityBundle> bundle;
  std::shared_ptr<const TileConversion> conversion;
  std::shared_ptr<const shadow::LocalEnvironment> base;  // occupancy, clearance, other times
  std::vector<TileUnit> units;

  const shadow::LocalEnvironment& at(shadow::UtcTime t) const {
    for (const TileUnit& u : units)
      if (t.unix_s >= u.t0 && t.unix_s <= u.t1) return *u.env;
    return *base;
  }
};

struct CityEnvironment::Slot {
  bool opening = false;
  bool cached = false;  // in lru_
  std::list<std::size_t>::iterator lru_pos;
  std::weak_ptr<const OpenTile> live;
  std::shared_ptr<const OpenTile> held;              // the cache's reference while cached
  std::string error;                                 // non-empty: refused
  std::shared_ptr<const TileConversion> conversion;  // fitted on first open, kept (PROJ is slow)
};

/// EPSG:4326 (latitude, longitude) <-> the city CRS's horizontal part, heights carried through.
struct CityEnvironment::Proj {
  PJ_CONTEXT* ctx = nullptr;
  PJ* geo_to_crs = nullptr;
  std::mutex mutex;

  explicit Proj(const std::string& crs) {
    ctx = proj_context_create();
    proj_context_set_enable_network(ctx, 0);
    proj_log_level(ctx, PJ_LOG_NONE);
    PJ* target = proj_create(ctx, crs.c_str());
    if (target && proj_get_type(target) == PJ_TYPE_COMPOUND_CRS) {
      PJ* horizontal = proj_crs_get_sub_crs(ctx, target, 0);
      proj_destroy(target);
      target = horizontal;
    }
    PJ* wgs84 = proj_create(ctx, "EPSG:4326");
    if (target && wgs84)
      geo_to_crs = proj_create_crs_to_crs_from_pj(ctx, wgs84, target, nullptr, nullptr);
    if (target) proj_destroy(target);
    if (wgs84) proj_destroy(wgs84);
    if (!geo_to_crs) {
      proj_context_destroy(ctx);
      throw CrsError("city CRS '" + crs + "': PROJ has no conversion from WGS 84");
    }
  }
  ~Proj() {
    proj_destroy(geo_to_crs);
    proj_context_destroy(ctx);
  }
  Eigen::Vector3d convert(const Eigen::Vector3d& p, PJ_DIRECTION direction) {
    std::lock_guard lock(mutex);
    const PJ_COORD r = proj_trans(geo_to_crs, direction, proj_coord(p.x(), p.y(), 0, 0));
    if (!std::isfinite(r.v[0]) || !std::isfinite(r.v[1])) {
      std::ostringstream os;
      os.precision(12);
      os << "(" << p.x() << ", " << p.y()
         << ") cannot be converted between WGS 84 and the city CRS";
      throw CrsError(os.str());
    }
    return {r.v[0], r.v[1], p.z()};
  }
};

Eigen::Vector3d CityEnvironment::from_wgs84(const Eigen::Vector3d& lat_lon_h) const {
  return proj_->convert(lat_lon_h, PJ_FWD);
}

Eigen::Vector3d CityEnvironment::to_wgs84(const Eigen::Vector3d& crs) const {
  return proj_->convert(crs, PJ_INV);
}

CityEnvironment::CityEnvironment(fs::path city_dir, fs::path atlas_dir,
                                 CityEnvironmentOptions options)
    : city_dir_(std::move(city_dir)), atlas_dir_(std::move(atlas_dir)), options_(options) {
  if (options_.max_open_tiles == 0) throw RangeError("city: max_open_tiles must be at least 1");
  city_ = mapping::load_city_manifest(city_dir_);
  if (city_.tiles.empty()) throw InputError(city_dir_.string() + ": city has no tiles");
  units_of_tile_.resize(city_.tiles.size());
  for (std::size_t i = 0; i < city_.tiles.size(); ++i) {
    const auto& b = city_.tiles[i].bounds;
    const long long gi = std::llround((b.min().x() - city_.grid_origin.x()) / city_.tile_size_m);
    const long long gj = std::llround((b.min().y() - city_.grid_origin.y()) / city_.tile_size_m);
    grid_.emplace_back(cell_key(gi, gj), i);
  }
  std::sort(grid_.begin(), grid_.end());
  if (!atlas_dir_.empty()) {
    atlas_ = shadow::load_city_atlas_manifest(atlas_dir_);
    const std::string digest = helio::sha256_file(city_dir_ / mapping::kCityManifestFile);
    if (atlas_->city_digest != digest)
      throw InputError(atlas_dir_.string() + ": atlas was built from another city (city_digest " +
                       atlas_->city_digest + ", " + city_dir_.string() + "/city.json has " +
                       digest + ")");
    if (atlas_->crs != city_.crs || atlas_->tile_size_m != city_.tile_size_m)
      throw InputError(atlas_dir_.string() + ": atlas CRS or tile size differ from the city's");
    for (std::size_t u = 0; u < atlas_->units.size(); ++u) {
      const auto& unit = atlas_->units[u];
      std::size_t t = 0;
      while (t < city_.tiles.size() && city_.tiles[t].id != unit.tile_id) ++t;
      if (t == city_.tiles.size())
        throw InputError(atlas_dir_.string() + ": unit " + unit.file + " names tile " +
                         unit.tile_id + ", which the city does not have");
      if (unit.slot_count == 0 || unit.first_slot + unit.slot_count > atlas_->slot_times.size())
        throw InputError(atlas_dir_.string() + ": unit " + unit.file + ": slots out of range");
      units_of_tile_[t].push_back(u);
    }
  }
  // Bounds: squares; heights from tile metadata (cheap: no octree is read).
  Eigen::AlignedBox2d xy;
  double z_lo = std::numeric_limits<double>::infinity(), z_hi = -z_lo;
  for (const auto& tile : city_.tiles) {
    xy.extend(tile.bounds);
    const auto md = mapping::load_bundle_metadata(city_dir_ / tile.file);
    z_lo = std::min(z_lo, tile.origin.h_m);
    const double top = md.bbox.isEmpty() ? 0.0 : md.bbox.max().z();
    z_hi = std::max(z_hi, tile.origin.h_m + top + mapping::VoxelizeOptions{}.air_above_m);
  }
  bounds_ = Eigen::AlignedBox3d(Eigen::Vector3d(xy.min().x(), xy.min().y(), z_lo),
                                Eigen::Vector3d(xy.max().x(), xy.max().y(), z_hi));
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < city_.tiles.size(); ++i) {
    const double d = (city_.tiles[i].bounds.center() - xy.center()).squaredNorm();
    if (d < best) best = d, reference_tile_ = i;
  }
  for (std::size_t i = 0; i < city_.tiles.size(); ++i) slots_.push_back(std::make_unique<Slot>());
  proj_ = std::make_unique<Proj>(city_.crs);
}

CityEnvironment::~CityEnvironment() {
  std::vector<std::shared_ptr<const OpenTile>> drop;
  {
    std::lock_guard lock(mutex_);
    for (auto& s : slots_) drop.push_back(std::move(s->held));
    lru_.clear();
  }
  drop.clear();
}

std::optional<std::size_t> CityEnvironment::tile_at(double x, double y) const {
  if (!std::isfinite(x) || !std::isfinite(y)) return std::nullopt;
  const double fi = std::floor((x - city_.grid_origin.x()) / city_.tile_size_m);
  const double fj = std::floor((y - city_.grid_origin.y()) / city_.tile_size_m);
  if (std::abs(fi) > 1e9 || std::abs(fj) > 1e9) return std::nullopt;
  const long long key = cell_key(static_cast<long long>(fi), static_cast<long long>(fj));
  const auto it = std::lower_bound(grid_.begin(), grid_.end(), std::make_pair(key, std::size_t{0}));
  if (it == grid_.end() || it->first != key) return std::nullopt;
  return it->second;
}

std::shared_ptr<const CityEnvironment::OpenTile> CityEnvironment::load(std::size_t index) const {
  const mapping::CityTile& tile = city_.tiles[index];
  // Only the thread that marked the slot opening gets here, so the slot's conversion is ours.
  Slot& slot = *slots_[index];
  auto t = std::make_shared<OpenTile>();
  auto bundle = std::make_shared<mapping::CityBundle>(mapping::load_bundle(city_dir_ / tile.file));
  if (!bundle->occupancy) throw InputError("bundle has no occupancy map");
  t->bundle = bundle;
  if (!slot.conversion) slot.conversion = std::make_shared<const TileConversion>(city_.crs, tile);
  t->conversion = slot.conversion;
  const Eigen::AlignedBox3d map_bounds = bundle->occupancy->bounds();
  auto make_env = [&](std::optional<shadow::Atlas> atlas) {
    const auto o = environment_options(map_bounds, atlas ? &*atlas : nullptr, options_.use,
                                       options_.shadow_mode);
    return std::make_shared<const shadow::LocalEnvironment>(bundle, o, std::move(atlas));
  };
  for (const std::size_t u : units_of_tile_[index]) {
    const shadow::CityAtlasUnit& unit = atlas_->units[u];
    const fs::path file = atlas_dir_ / unit.file;
    std::optional<shadow::Atlas> atlas;
    try {
      atlas.emplace(shadow::Atlas::open(file, bundle->metadata.bundle_id));
    } catch (const Error& e) {
      throw InputError("atlas unit " + unit.file + " refused: " + e.what());
    }
    const double half = 0.5 * atlas_->step_s;
    TileUnit tu;
    tu.t0 = atlas_->slot_times[unit.first_slot].unix_s - half;
    tu.t1 = atlas_->slot_times[unit.first_slot + unit.slot_count - 1].unix_s + half;
    tu.env = make_env(std::move(atlas));
    t->units.push_back(std::move(tu));
  }
  t->base = t->units.empty() ? make_env(std::nullopt) : t->units.front().env;
  return t;
}

std::shared_ptr<const CityEnvironment::OpenTile> CityEnvironment::acquire(std::size_t index) const {
  Slot& slot = *slots_[index];
  std::unique_lock lock(mutex_);
  for (;;) {
    if (slot.cached) {
      lru_.splice(lru_.begin(), lru_, slot.lru_pos);
      return slot.held;
    }
    if (auto alive = slot.live.lock()) {  // evicted but still in use: take it back
      lru_.push_front(index);
      slot.lru_pos = lru_.begin();
      slot.cached = true;
      slot.held = alive;
      return alive;
    }
    if (!slot.error.empty()) throw InputError(slot.error);
    if (slot.opening) {
      released_.wait(lock);
      continue;
    }
    if (live_ + opening_ < options_.max_open_tiles) break;
    if (!lru_.empty()) {
      // Close the least recently used; its tile dies when its last query ends, outside the lock
      // (the deleter takes the lock).
      Slot& victim = *slots_[lru_.back()];
      lru_.pop_back();
      victim.cached = false;
      std::shared_ptr<const OpenTile> drop = std::move(victim.held);
      lock.unlock();
      drop.reset();
      lock.lock();
      continue;
    }
    released_.wait(lock);  // every open tile is in use by another query
  }
  slot.opening = true;
  ++opening_;
  lock.unlock();
  std::shared_ptr<const OpenTile> loaded;
  std::string error;
  try {
    loaded = load(index);
  } catch (const std::exception& e) {
    error = "tile " + city_.tiles[index].id + " (" +
            (city_dir_ / city_.tiles[index].file).string() + "): " + e.what();
  }
  lock.lock();
  slot.opening = false;
  --opening_;
  if (!loaded) {
    slot.error = error;
    released_.notify_all();
    throw InputError(error);
  }
  ++live_;
  ++opens_;
  peak_ = std::max(peak_, live_);
  // The counted reference: when the last user lets go, the tile closes and frees its place.
  std::shared_ptr<const OpenTile> counted(loaded.get(), [this, keep = loaded](const OpenTile*) {
    {
      std::lock_guard l(mutex_);
      --live_;
    }
    released_.notify_all();
  });
  slot.live = counted;
  slot.held = counted;
  lru_.push_front(index);
  slot.lru_pos = lru_.begin();
  slot.cached = true;
  released_.notify_all();
  return counted;
}

std::size_t CityEnvironment::open_tiles() const {
  std::lock_guard lock(mutex_);
  return live_;
}
std::size_t CityEnvironment::peak_open_tiles() const {
  std::lock_guard lock(mutex_);
  return peak_;
}
std::size_t CityEnvironment::tile_opens() const {
  std::lock_guard lock(mutex_);
  return opens_;
}

Eigen::Vector3d CityEnvironment::to_tile_frame(std::size_t tile, const Eigen::Vector3d& crs) const {
  return acquire(tile)->conversion->to_tile(crs);
}

std::shared_ptr<const shadow::LocalEnvironment> CityEnvironment::tile_environment(
    std::size_t tile, shadow::UtcTime t) const {
  auto open = acquire(tile);
  const shadow::LocalEnvironment& env = open->at(t);
  return {open, &env};  // aliasing: keeps the tile open
}

Eigen::AlignedBox3d CityEnvironment::bounds() const { return bounds_; }

shadow::Occupancy CityEnvironment::occupancy(const Eigen::Vector3d& p) const {
  const auto tile = tile_at(p.x(), p.y());
  if (!tile) return shadow::Occupancy::unknown;
  const auto open = acquire(*tile);
  return open->base->occupancy(open->conversion->to_tile(p));
}

double CityEnvironment::clearance(const Eigen::Vector3d& p) const {
  const auto tile = tile_at(p.x(), p.y());
  if (!tile) return 0.0;
  const auto open = acquire(*tile);
  return open->base->clearance(open->conversion->to_tile(p));
}

bool CityEnvironment::sunlit(const Eigen::Vector3d& p, shadow::UtcTime t) const {
  const auto tile = tile_at(p.x(), p.y());
  if (!tile) return false;
  const auto open = acquire(*tile);
  return open->at(t).sunlit(open->conversion->to_tile(p), t);
}

double CityEnvironment::solar_power(const shadow::Pose& pose, shadow::UtcTime t) const {
  const auto tile = tile_at(pose.position.x(), pose.position.y());
  if (!tile) return 0.0;
  const auto open = acquire(*tile);
  shadow::Pose local = pose;
  local.position = open->conversion->to_tile(pose.position);
  return open->at(t).solar_power(local, t);
}

shadow::SunPosition CityEnvironment::sun(shadow::UtcTime t) const {
  return acquire(reference_tile_)->at(t).sun(t);
}

template <class F>
void CityEnvironment::for_each_tile(const std::vector<Eigen::Vector3d>& positions, F&& f) const {
  if (positions.empty()) return;
  // Common case first: every position in the first one's square (comparisons only).
  const auto first = tile_at(positions[0].x(), positions[0].y());
  if (first) {
    const auto& b = city_.tiles[*first].bounds;
    bool inside = true;
    for (const Eigen::Vector3d& p : positions)
      inside = inside && p.x() >= b.min().x() && p.x() < b.max().x() && p.y() >= b.min().y() &&
               p.y() < b.max().y();
    if (inside) {
      f(*first, static_cast<const std::vector<std::size_t>*>(nullptr));
      return;
    }
  }
  // Counting sort by tile (positions in no tile last), stable within a tile.
  const std::size_t none = city_.tiles.size();
  std::vector<std::size_t> tile_of(positions.size());
  std::vector<std::size_t> start(none + 2, 0);
  for (std::size_t i = 0; i < positions.size(); ++i) {
    tile_of[i] = tile_at(positions[i].x(), positions[i].y()).value_or(none);
    ++start[tile_of[i] + 1];
  }
  for (std::size_t t = 1; t < start.size(); ++t) start[t] += start[t - 1];
  std::vector<std::size_t> order(positions.size());
  std::vector<std::size_t> next(start.begin(), start.end() - 1);
  for (std::size_t i = 0; i < positions.size(); ++i) order[next[tile_of[i]]++] = i;
  std::vector<std::size_t> group;
  for (std::size_t t = 0; t <= none; ++t) {
    if (start[t] == start[t + 1]) continue;
    group.assign(order.begin() + start[t], order.begin() + start[t + 1]);
    f(t == none ? kNoTile : t, &group);
  }
}

namespace {

/// The positions of a tile's group (all of `in` when idx is null) converted into its frame.
template <class T, class Position>
std::vector<T> gather(const std::vector<T>& in, const std::vector<std::size_t>* idx,
                      const TileConversion& c, const Position& position) {
  const std::size_t n = idx ? idx->size() : in.size();
  std::vector<T> out(n);
  for (std::size_t k = 0; k < n; ++k) {
    out[k] = in[idx ? (*idx)[k] : k];
    position(out[k]) = c.to_tile(position(out[k]));
  }
  return out;
}

/// Writes a group's answers back to their places.
template <class Out, class R>
void scatter(Out& out, const std::vector<std::size_t>* idx, const R& r) {
  for (std::size_t k = 0; k < r.size(); ++k) out[idx ? (*idx)[k] : k] = r[k];
}

Eigen::Vector3d& point_of(Eigen::Vector3d& p) { return p; }
Eigen::Vector3d& position_of(shadow::Pose& p) { return p.position; }

}  // namespace

std::vector<shadow::Occupancy> CityEnvironment::occupancy_batch(
    const std::vector<Eigen::Vector3d>& points) const {
  std::vector<shadow::Occupancy> out(points.size(), shadow::Occupancy::unknown);
  for_each_tile(points, [&](std::size_t tile, const std::vector<std::size_t>* idx) {
    if (tile == kNoTile) return;
    const auto open = acquire(tile);
    scatter(out, idx,
            open->base->occupancy_batch(gather(points, idx, *open->conversion, point_of)));
  });
  return out;
}

std::vector<double> CityEnvironment::clearance_batch(
    const std::vector<Eigen::Vector3d>& points) const {
  std::vector<double> out(points.size(), 0.0);
  for_each_tile(points, [&](std::size_t tile, const std::vector<std::size_t>* idx) {
    if (tile == kNoTile) return;
    const auto open = acquire(tile);
    scatter(out, idx,
            open->base->clearance_batch(gather(points, idx, *open->conversion, point_of)));
  });
  return out;
}

std::vector<bool> CityEnvironment::sunlit_batch(const std::vector<Eigen::Vector3d>& points,
                                                shadow::UtcTime t) const {
  std::vector<bool> out(points.size(), false);
  for_each_tile(points, [&](std::size_t tile, const std::vector<std::size_t>* idx) {
    if (tile == kNoTile) return;
    const auto open = acquire(tile);
    const auto local = gather(points, idx, *open->conversion, point_of);
    if (!idx) {
      out = open->at(t).sunlit_batch(local, t);
      return;
    }
    scatter(out, idx, open->at(t).sunlit_batch(local, t));
  });
  return out;
}

std::vector<double> CityEnvironment::solar_power_batch(const std::vector<shadow::Pose>& poses,
                                                       shadow::UtcTime t) const {
  std::vector<double> out(poses.size(), 0.0);
  std::vector<Eigen::Vector3d> positions(poses.size());
  for (std::size_t i = 0; i < poses.size(); ++i) positions[i] = poses[i].position;
  for_each_tile(positions, [&](std::size_t tile, const std::vector<std::size_t>* idx) {
    if (tile == kNoTile) return;
    const auto open = acquire(tile);
    scatter(out, idx,
            open->at(t).solar_power_batch(gather(poses, idx, *open->conversion, position_of), t));
  });
  return out;
}

server::BundleInfo CityEnvironment::info() const {
  server::BundleInfo i;
  i.kind = "city";
  i.bundle_id = city_dir_.filename().string();
  i.crs = city_.crs;
  const mapping::GeoPoint& o = city_.tiles[reference_tile_].origin;
  i.origin_lat_deg = o.lat_deg;
  i.origin_lon_deg = o.lon_deg;
  i.origin_h_m = o.h_m;
  i.resolution_m = city_.resolution_m;
  i.atlas = atlas_dir_.empty() ? std::string() : atlas_dir_.filename().string();
  if (atlas_ && !atlas_->slot_times.empty())
    i.atlas_slots = {atlas_->slot_times.size(), atlas_->slot_times.front(),
                     atlas_->slot_times.back(), atlas_->step_s};
  i.tiles = city_.tiles.size();
  i.tile_size_m = city_.tile_size_m;
  return i;
}

}  // namespace helio::app

// ---- CityMissionEnvironment: a city in one tile's topocentric frame ----

namespace helio::app {
namespace {

/// Largest difference from PROJ of the frame -> CRS fit that routes points to tiles, metres.
/// A point within it of a square's edge may go to the neighbour, which maps its whole square
/// too (docs/city.md, "Coverage"), so only routing, never an answer's geometry, depends on it.
constexpr double kMaxRoutingErrorM = 0.01;
/// Sample grid of the city-wide routing fit, per axis.
constexpr int kCitySamples = 13;
/// Margin of routing's fast path inside a tile's square, metres: far above the frame's
/// departure from a map linear in height between the corners (millimetres over a tile).
constexpr double kSureInsideM = 1.0;

/// out = sum_k c_k basis_k(p - centre): the quadratic map of TileConversion, fitted to pairs.
struct QuadraticMap {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  Eigen::Matrix<double, 9, 3> c = Eigen::Matrix<double, 9, 3>::Zero();
  Eigen::Vector3d operator()(const Eigen::Vector3d& p) const {
    const Eigen::Vector3d d = p - centre;
    return c.transpose() * basis(d.x(), d.y(), d.z());
  }
};

QuadraticMap fit_map(const std::vector<Eigen::Vector3d>& in,
                     const std::vector<Eigen::Vector3d>& out, const Eigen::Vector3d& centre) {
  Eigen::MatrixXd a(in.size(), 9), y(in.size(), 3);
  for (std::size_t r = 0; r < in.size(); ++r) {
    const Eigen::Vector3d d = in[r] - centre;
    a.row(static_cast<Eigen::Index>(r)) = basis(d.x(), d.y(), d.z()).transpose();
    y.row(static_cast<Eigen::Index>(r)) = out[r].transpose();
  }
  QuadraticMap m;
  m.centre = centre;
  m.c = a.colPivHouseholderQr().solve(y);
  return m;
}

/// CRS points over a square (grown by kConversionBorderM) at heights h0 + rel: on the grid
/// corners (fit) or the offset cell centres (check).
std::vector<Eigen::Vector3d> crs_samples(const Eigen::AlignedBox2d& square, double h0, int n,
                                         bool offset, const std::vector<double>& rel) {
  const Eigen::Vector2d lo = square.min().array() - kConversionBorderM;
  const Eigen::Vector2d size = square.sizes().array() + 2 * kConversionBorderM;
  std::vector<Eigen::Vector3d> out;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (const double h : rel) {
        const double fi = offset ? (i + 0.5) / n : double(i) / (n - 1);
        const double fj = offset ? (j + 0.5) / n : double(j) / (n - 1);
        out.emplace_back(lo.x() + fi * size.x(), lo.y() + fj * size.y(), h0 + h);
      }
  return out;
}

const std::vector<double> kFitHeights(std::begin(kFitHeightsRel), std::end(kFitHeightsRel));
const std::vector<double> kCheckHeights(std::begin(kCheckHeightsRel), std::end(kCheckHeightsRel));

}  // namespace

struct CityMissionEnvironment::Fits {
  std::string crs;
  mapping::GeoPoint origin;
  mutable std::mutex mutex;  // PROJ objects are not thread-safe
  mapping::Georeference frame;
  QuadraticMap city_to_crs;                   // routing guess
  std::vector<QuadraticMap> to_crs, to_tile;  // per tile
  // Routing's fast path: per tile, a box of frame xy whose points (at heights z_lo..z_hi) are
  // inside the tile's square by more than kSureInsideM, where route() needs no fit.
  std::vector<Eigen::AlignedBox2d> surely_inside;
  double z_lo = 0, z_hi = 0;
  Fits(const std::string& c, const mapping::GeoPoint& o) : crs(c), origin(o), frame(c, o) {}
};

namespace {

/// Fits frame -> CRS over `square` and checks it against PROJ; returns the map.
QuadraticMap fit_to_crs(const mapping::Georeference& frame, const Eigen::AlignedBox2d& square,
                        double h0, int n, double limit_m, const std::string& what) {
  const auto fit = crs_samples(square, h0, n, false, kFitHeights);
  std::vector<Eigen::Vector3d> in;
  for (const auto& p : fit) in.push_back(frame.to_local(p));
  const Eigen::Vector3d c = frame.to_local({square.center().x(), square.center().y(), h0});
  const QuadraticMap m = fit_map(in, fit, c);
  double err = 0;
  for (const auto& p : crs_samples(square, h0, n - 1, true, kCheckHeights))
    err = std::max(err, (m(frame.to_local(p)) - p).norm());
  if (!(err <= limit_m))
    throw CrsError(what + ": frame -> CRS conversion is " + std::to_string(err) +
                   " m from PROJ's (limit " + std::to_string(limit_m) + " m)");
  return m;
}

}  // namespace

CityMissionEnvironment::CityMissionEnvironment(std::shared_ptr<const CityEnvironment> city,
                                               std::size_t frame_tile,
                                               std::optional<Eigen::AlignedBox3d> box)
    : city_(std::move(city)), frame_tile_(frame_tile), last_tile_(frame_tile) {
  if (!city_) throw RangeError("city mission: no city");
  const mapping::CityManifest& m = city_->manifest();
  if (frame_tile_ >= m.tiles.size()) throw RangeError("city mission: frame tile out of range");
  auto fits = std::make_shared<Fits>(m.crs, m.tiles[frame_tile_].origin);
  Eigen::AlignedBox3d cb = city_->bounds();
  // The city's bounds take the default air above the roofs; the import may have mapped more
  // (`--air-above`, the same for every tile): read it off the frame tile's octree.
  {
    const auto frame_env = city_->tile_environment(frame_tile_, shadow::UtcTime{});
    const Eigen::AlignedBox3d& roofs = frame_env->bundle().metadata.bbox;
    const double air = frame_env->bounds().max().z() - (roofs.isEmpty() ? 0.0 : roofs.max().z());
    cb.max().z() += std::max(0.0, air - mapping::VoxelizeOptions{}.air_above_m);
  }
  const Eigen::AlignedBox2d city_xy(cb.min().head<2>(), cb.max().head<2>());
  fits->city_to_crs = fit_to_crs(fits->frame, city_xy, cb.min().z(), kCitySamples,
                                 kMaxRoutingErrorM * 100, city_->city_dir().string());
  Eigen::AlignedBox3d b;
  for (const mapping::CityTile& tile : m.tiles) {
    const std::string what = "tile " + tile.id;
    fits->to_crs.push_back(fit_to_crs(fits->frame, tile.bounds, tile.origin.h_m, kFitSamples,
                                      kMaxRoutingErrorM, what));
    // Frame -> tile frame: both topocentric, so a rigid map the quadratic holds exactly.
    const mapping::Georeference tile_geo(m.crs, tile.origin);
    std::vector<Eigen::Vector3d> in, out;
    for (const auto& p :
         crs_samples(tile.bounds, tile.origin.h_m, kFitSamples, false, kFitHeights)) {
      in.push_back(fits->frame.to_local(p));
      out.push_back(tile_geo.to_local(p));
    }
    fits->to_tile.push_back(fit_map(in, out, fits->to_crs.back().centre));
    double err = 0;
    for (const auto& p :
         crs_samples(tile.bounds, tile.origin.h_m, kCheckSamples, true, kCheckHeights))
      err = std::max(err,
                     (fits->to_tile.back()(fits->frame.to_local(p)) - tile_geo.to_local(p)).norm());
    if (!(err <= kMaxConversionErrorM))
      throw CrsError(what + ": frame -> tile conversion is " + std::to_string(err) +
                     " m from PROJ's");
    // The square's corners in the frame (a quadrilateral turned by the meridian convergence,
    // leaning a little with height): the box inside all its sides, shrunk by the margin.
    constexpr double kInf = std::numeric_limits<double>::infinity();
    Eigen::AlignedBox2d inside(Eigen::Vector2d::Constant(-kInf), Eigen::Vector2d::Constant(kInf));
    for (int c = 0; c < 4; ++c)
      for (const double z : {cb.min().z(), cb.max().z()}) {
        const Eigen::Vector2d q =
            tile.bounds.corner(static_cast<Eigen::AlignedBox2d::CornerType>(c));
        const Eigen::Vector3d l = fits->frame.to_local({q.x(), q.y(), z});
        b.extend(l);
        // Corner c is bit 0: x max, bit 1: y max (Eigen's order).
        if (c & 1)
          inside.max().x() = std::min(inside.max().x(), l.x());
        else
          inside.min().x() = std::max(inside.min().x(), l.x());
        if (c & 2)
          inside.max().y() = std::min(inside.max().y(), l.y());
        else
          inside.min().y() = std::max(inside.min().y(), l.y());
      }
    inside.min().array() += kSureInsideM;
    inside.max().array() -= kSureInsideM;
    fits->surely_inside.push_back(inside);
  }
  fits->z_lo = cb.min().z();
  fits->z_hi = cb.max().z();
  if (box) {
    b = b.intersection(*box);
    if (b.isEmpty() || (b.sizes().array() <= 0).any())
      throw RangeError("city mission: the planning box does not meet the city");
  }
  bounds_ = b;
  fits_ = std::move(fits);
}

CityMissionEnvironment::CityMissionEnvironment(std::shared_ptr<const CityEnvironment> city,
                                               std::size_t frame_tile,
                                               std::shared_ptr<const Fits> fits,
                                               const Eigen::AlignedBox3d& bounds)
    : city_(std::move(city)),
      frame_tile_(frame_tile),
      fits_(std::move(fits)),
      bounds_(bounds),
      last_tile_(frame_tile) {}

CityMissionEnvironment::~CityMissionEnvironment() = default;

std::shared_ptr<const CityMissionEnvironment> CityMissionEnvironment::with_box(
    const Eigen::AlignedBox3d& box) const {
  Eigen::AlignedBox3d b = bounds_.intersection(box);
  if (b.isEmpty()) b = bounds_;
  return std::shared_ptr<const CityMissionEnvironment>(
      new CityMissionEnvironment(city_, frame_tile_, fits_, b));
}

const mapping::GeoPoint& CityMissionEnvironment::origin() const { return fits_->origin; }

Eigen::Vector3d CityMissionEnvironment::from_crs(const Eigen::Vector3d& crs) const {
  std::lock_guard lock(fits_->mutex);
  return fits_->frame.to_local(crs);
}

CityMissionEnvironment::Routed CityMissionEnvironment::route(const Eigen::Vector3d& p) const {
  const auto in_tile = [&](std::size_t t) -> Routed {
    if (t == frame_tile_) return {t, p};
    return {t, fits_->to_tile[t](p)};
  };
  // Fast path: searches query long runs of points in one tile. Well inside the last tile's
  // square the fits below would route there too.
  const std::size_t last = last_tile_.load(std::memory_order_relaxed);
  if (p.z() >= fits_->z_lo && p.z() <= fits_->z_hi &&
      fits_->surely_inside[last].contains(p.head<2>()))
    return in_tile(last);
  const Eigen::Vector3d guess = fits_->city_to_crs(p);
  auto tile = city_->tile_at(guess.x(), guess.y());
  if (!tile) return {kNoTile, p};
  // Refine with the tile's own fit; move at most once (the guess is within 10 cm).
  const Eigen::Vector3d crs = fits_->to_crs[*tile](p);
  if (const auto t2 = city_->tile_at(crs.x(), crs.y()); t2 != tile) {
    if (!t2) return {kNoTile, p};
    tile = t2;
  }
  last_tile_.store(*tile, std::memory_order_relaxed);
  return in_tile(*tile);
}

std::optional<Eigen::Vector3d> CityMissionEnvironment::to_crs(const Eigen::Vector3d& p) const {
  const Routed r = route(p);
  if (r.tile == kNoTile) return std::nullopt;
  return fits_->to_crs[r.tile](p);
}

shadow::Occupancy CityMissionEnvironment::occupancy(const Eigen::Vector3d& p) const {
  const Routed r = route(p);
  if (r.tile == kNoTile) return shadow::Occupancy::unknown;
  return city_->tile_environment(r.tile, shadow::UtcTime{})->occupancy(r.local);
}

double CityMissionEnvironment::clearance(const Eigen::Vector3d& p) const {
  const Routed r = route(p);
  if (r.tile == kNoTile) return 0.0;
  return city_->tile_environment(r.tile, shadow::UtcTime{})->clearance(r.local);
}

bool CityMissionEnvironment::sunlit(const Eigen::Vector3d& p, shadow::UtcTime t) const {
  const Routed r = route(p);
  if (r.tile == kNoTile) return false;
  return city_->tile_environment(r.tile, t)->sunlit(r.local, t);
}

double CityMissionEnvironment::solar_power(const shadow::Pose& pose, shadow::UtcTime t) const {
  const Routed r = route(pose.position);
  if (r.tile == kNoTile) return 0.0;
  shadow::Pose local = pose;
  local.position = r.local;
  return city_->tile_environment(r.tile, t)->solar_power(local, t);
}

shadow::SunPosition CityMissionEnvironment::sun(shadow::UtcTime t) const {
  return city_->tile_environment(frame_tile_, t)->sun(t);
}

namespace {

/// Routed points grouped by tile: f(tile, indices, local points) once per tile met.
template <class Route, class F>
void group_by_tile(const std::vector<Eigen::Vector3d>& points, const Route& route, F&& f) {
  std::vector<std::pair<std::size_t, std::size_t>> order;  // (tile, index)
  std::vector<Eigen::Vector3d> local(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    const auto r = route(points[i]);
    local[i] = r.local;
    if (r.tile != kNoTile) order.emplace_back(r.tile, i);
  }
  std::stable_sort(order.begin(), order.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<std::size_t> idx;
  std::vector<Eigen::Vector3d> pts;
  for (std::size_t s = 0; s < order.size();) {
    std::size_t e = s;
    idx.clear();
    pts.clear();
    for (; e < order.size() && order[e].first == order[s].first; ++e) {
      idx.push_back(order[e].second);
      pts.push_back(local[order[e].second]);
    }
    f(order[s].first, idx, pts);
    s = e;
  }
}

}  // namespace

std::vector<shadow::Occupancy> CityMissionEnvironment::occupancy_batch(
    const std::vector<Eigen::Vector3d>& points) const {
  std::vector<shadow::Occupancy> out(points.size(), shadow::Occupancy::unknown);
  group_by_tile(
      points, [this](const Eigen::Vector3d& p) { return route(p); },
      [&](std::size_t tile, const auto& idx, const auto& pts) {
        const auto r = city_->tile_environment(tile, shadow::UtcTime{})->occupancy_batch(pts);
        for (std::size_t k = 0; k < idx.size(); ++k) out[idx[k]] = r[k];
      });
  return out;
}

std::vector<bool> CityMissionEnvironment::sunlit_batch(const std::vector<Eigen::Vector3d>& points,
                                                       shadow::UtcTime t) const {
  std::vector<bool> out(points.size(), false);
  group_by_tile(
      points, [this](const Eigen::Vector3d& p) { return route(p); },
      [&](std::size_t tile, const auto& idx, const auto& pts) {
        const auto r = city_->tile_environment(tile, t)->sunlit_batch(pts, t);
        for (std::size_t k = 0; k < idx.size(); ++k) out[idx[k]] = r[k];
      });
  return out;
}

// ---- plan on a served city ----

std::optional<std::string> atlas_time_problem(const CityEnvironment& city,
                                              shadow::UtcTime departure, double horizon_s) {
  const auto& atlas = city.atlas_manifest();
  if (!atlas || atlas->slot_times.empty()) return std::nullopt;
  const double half = 0.5 * atlas->step_s;
  const double t0 = atlas->slot_times.front().unix_s - half;
  const double t1 = atlas->slot_times.back().unix_s + half;
  if (departure.unix_s >= t0 && departure.unix_s + horizon_s <= t1) return std::nullopt;
  std::ostringstream os;
  os << "the flight from " << shadow::format_iso8601(departure) << " for up to " << horizon_s
     << " s leaves the city atlas's time range " << shadow::format_iso8601(shadow::UtcTime{t0})
     << " .. " << shadow::format_iso8601(shadow::UtcTime{t1});
  return os.str();
}

server::MissionFrameFactory city_mission_frames(std::shared_ptr<const CityEnvironment> city) {
  struct Frames {
    std::mutex mutex;
    std::map<std::size_t, std::shared_ptr<const CityMissionEnvironment>> by_tile;
  };
  auto frames = std::make_shared<Frames>();
  return [city = std::move(city), frames](const Eigen::Vector3d& start, const Eigen::Vector3d& goal,
                                          double margin_m, shadow::UtcTime departure,
                                          double horizon_s) {
    for (const auto& [p, name] : {std::pair{start, "start"}, std::pair{goal, "goal"}})
      if (!city->tile_at(p.x(), p.y())) {
        std::ostringstream os;
        os.precision(10);
        os << name << " (" << p.x() << ", " << p.y() << ") in " << city->manifest().crs
           << " is in no tile of the city";
        throw InputError(os.str());
      }
    if (auto problem = atlas_time_problem(*city, departure, horizon_s))
      throw InputError("departure: " + *problem +
                       "; depart inside it, shorten planning.max_flight_time_s, or build the "
                       "atlas for the flight's hours");
    const std::size_t tile = *city->tile_at(start.x(), start.y());
    std::shared_ptr<const CityMissionEnvironment> whole;
    {
      std::lock_guard<std::mutex> lock(frames->mutex);
      auto& e = frames->by_tile[tile];
      if (!e) e = std::make_shared<const CityMissionEnvironment>(city, tile);
      whole = e;
    }
    constexpr double kInf = std::numeric_limits<double>::infinity();
    Eigen::AlignedBox3d box;
    box.extend(whole->from_crs(start));
    box.extend(whole->from_crs(goal));
    box.min() -= Eigen::Vector3d(margin_m, margin_m, 0);
    box.max() += Eigen::Vector3d(margin_m, margin_m, 0);
    box.min().z() = -kInf;
    box.max().z() = kInf;
    const std::shared_ptr<const CityMissionEnvironment> env = whole->with_box(box);
    server::MissionFrame f;
    f.env = env;
    f.from_served = [env](const Eigen::Vector3d& p) { return env->from_crs(p); };
    f.to_served = [env](const Eigen::Vector3d& p) { return env->to_crs(p); };
    f.crs = city->manifest().crs;
    f.tile = city->manifest().tiles[tile].id;
    return f;
  };
}

}  // namespace helio::app
