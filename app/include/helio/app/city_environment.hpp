// A shadow::Environment over a whole city of tiles (mapping/city.hpp) and its city atlas
// (shadow/city_atlas.hpp): what `helio serve CITY --atlas ATLASDIR` and `helio query CITY`
// answer (docs/world.md, "A city").
//
// Coordinates are the city's projected CRS: easting, northing (metres) and the sources' height
// (metres, the height the import carried through, which PROJ's topocentric frames take as the
// height above the WGS 84 ellipsoid). Each point goes to the tile whose half-open square holds
// (easting, northing), is converted into that tile's topocentric frame, and is answered by the
// tile's shadow::LocalEnvironment (built by app::environment_options, the policy of
// open_world). Points in no tile: unknown, clearance 0, not sunlit, no power.
//
// The conversion CRS -> tile frame is a per-tile polynomial fitted to PROJ when the tile opens
// (quadratic in easting and northing, linear in height and in height times easting and
// northing: the frame's curvature and the tilt of the vertical across the tile); the fit is
// checked against PROJ on a second grid at open and refused beyond kMaxConversionErrorM.
//
// Tiles open lazily (bundle loaded, atlas units memory-mapped) and at most max_open_tiles are
// alive at once: opening another closes the least recently used; a tile in use by a query stays
// alive until that query ends, and a query that finds every open tile in use waits for one.
// A tile whose bundle or atlas unit is refused (a corrupt unit fails its SHA-256) stays refused:
// queries at its points throw InputError naming the tile; the other tiles keep answering.
#pragma once

#include "helio/app/world.hpp"
#include "helio/mapping/city.hpp"
#include "helio/shadow/city_atlas.hpp"
#include "helio/shadow/environment.hpp"
#include "helio/shadow/shadow_mode.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <filesystem>
#include <list>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

namespace helio::app {

/// Largest difference between the fitted CRS -> tile conversion and PROJ's, metres.
inline constexpr double kMaxConversionErrorM = 1e-3;
/// Heights (relative to a tile's origin) over which the conversion is fitted and checked, m.
inline constexpr double kConversionMinHeightM = -100.0;
inline constexpr double kConversionMaxHeightM = 1000.0;
/// How far beyond its square a tile's conversion is fitted and checked, metres.
inline constexpr double kConversionBorderM = 2.0;

struct CityEnvironmentOptions {
  std::size_t max_open_tiles = 8;  ///< Tiles alive at once, >= 1.
  WorldUse use;                    ///< Solar model, clearance cap, fixed sun (tile ENU).
  shadow::ShadowMode shadow_mode = shadow::ShadowMode::atlas;
};

/// The CRS -> tile-frame conversion of one tile (see above).
class TileConversion {
 public:
  /// Fits the conversion of tile `tile` of a city in `crs` to PROJ (mapping::Georeference, the
  /// conversion the import used) and checks it; throws CrsError beyond
  /// kMaxConversionErrorM or when PROJ cannot convert.
  TileConversion(const std::string& crs, const mapping::CityTile& tile);
  /// (easting, northing, height) -> tile frame metres.
  Eigen::Vector3d to_tile(const Eigen::Vector3d& crs) const {
    const double u = crs.x() - centre_.x(), v = crs.y() - centre_.y(), h = crs.z() - h0_;
    Eigen::Vector3d out;
    for (int k = 0; k < 3; ++k) {
      const double* c = &c_[k][0];
      out[k] = c[0] + u * (c[1] + u * c[3] + v * c[4]) + v * (c[2] + v * c[5]) +
               h * (c[6] + u * c[7] + v * c[8]);
    }
    return out;
  }
  /// Largest difference from PROJ found by the check at construction, metres.
  double checked_error_m() const { return checked_error_m_; }

 private:
  Eigen::Vector2d centre_;
  double h0_ = 0;
  double c_[3][9] = {};  // per frame axis, the coefficients of {1, u, v, uu, uv, vv, h, hu, hv}
  double checked_error_m_ = 0;
};

class CityEnvironment final : public shadow::Environment {
 public:
  /// Reads CITY/city.json and, when atlas_dir is not empty, ATLASDIR/atlas.json (whose city
  /// digest must be the SHA-256 of this city.json, and whose CRS and tile size must match).
  /// Throws InputError naming the file at fault, RangeError for max_open_tiles 0.
  CityEnvironment(std::filesystem::path city_dir, std::filesystem::path atlas_dir,
                  CityEnvironmentOptions options = {});
  ~CityEnvironment() override;
  CityEnvironment(const CityEnvironment&) = delete;
  CityEnvironment& operator=(const CityEnvironment&) = delete;

  /// x, y: the bounding box of the tiles' squares (CRS metres); z: from the lowest tile origin
  /// (the city's ground) to the highest roof plus the default air above (VoxelizeOptions).
  Eigen::AlignedBox3d bounds() const override;
  shadow::Occupancy occupancy(const Eigen::Vector3d& p) const override;
  double clearance(const Eigen::Vector3d& p) const override;
  bool sunlit(const Eigen::Vector3d& p, shadow::UtcTime t) const override;
  double solar_power(const shadow::Pose& pose, shadow::UtcTime t) const override;
  /// The sun at the origin of the reference tile (the tile nearest the bounds' centre),
  /// direction in that tile's frame. Per-point answers use each tile's own sun.
  shadow::SunPosition sun(shadow::UtcTime t) const override;

  std::vector<shadow::Occupancy> occupancy_batch(
      const std::vector<Eigen::Vector3d>& points) const override;
  std::vector<double> clearance_batch(const std::vector<Eigen::Vector3d>& points) const override;
  std::vector<bool> sunlit_batch(const std::vector<Eigen::Vector3d>& points,
                                 shadow::UtcTime t) const override;
  std::vector<double> solar_power_batch(const std::vector<shadow::Pose>& poses,
                                        shadow::UtcTime t) const override;

  const mapping::CityManifest& manifest() const { return city_; }
  /// The city atlas's manifest, if the city was opened with one.
  const std::optional<shadow::CityAtlasManifest>& atlas_manifest() const { return atlas_; }
  const std::filesystem::path& city_dir() const { return city_dir_; }
  /// Index into manifest().tiles of the tile whose square holds (x, y), if any.
  std::optional<std::size_t> tile_at(double x, double y) const;
  /// The tile's conversion (opens the tile; throws InputError if the tile is refused).
  Eigen::Vector3d to_tile_frame(std::size_t tile, const Eigen::Vector3d& crs) const;
  /// The tile's LocalEnvironment whose atlas unit answers time t (opens the tile), kept alive
  /// by the returned pointer.
  std::shared_ptr<const shadow::LocalEnvironment> tile_environment(std::size_t tile,
                                                                   shadow::UtcTime t) const;

  /// (latitude deg, longitude deg, ellipsoidal height m) -> (easting, northing, height) of the
  /// city's CRS, through PROJ (EPSG:4326 -> the CRS's horizontal part; height carried through,
  /// as the import does). Thread-safe (one PROJ object behind a mutex). Throws CrsError when
  /// PROJ cannot convert the point.
  Eigen::Vector3d from_wgs84(const Eigen::Vector3d& lat_lon_h) const;
  /// The inverse: city CRS -> (latitude, longitude, height).
  Eigen::Vector3d to_wgs84(const Eigen::Vector3d& crs) const;

  /// What the server's info method answers (kind "city", CRS, tiles, bounds).
  server::BundleInfo info() const;

  /// Tiles alive now, the most alive at once so far, and tile opens so far (for tests).
  std::size_t open_tiles() const;
  std::size_t peak_open_tiles() const;
  std::size_t tile_opens() const;

 private:
  struct OpenTile;
  struct Slot;
  struct Proj;
  std::shared_ptr<const OpenTile> acquire(std::size_t tile) const;
  std::shared_ptr<const OpenTile> load(std::size_t tile) const;
  /// Calls f(tile, indices) once per tile the positions fall in (indices into positions, in
  /// order; null when every position is in that one tile, the common case); positions in no
  /// tile go to f with tile == npos.
  template <class F>
  void for_each_tile(const std::vector<Eigen::Vector3d>& positions, F&& f) const;

  std::filesystem::path city_dir_, atlas_dir_;
  CityEnvironmentOptions options_;
  mapping::CityManifest city_;
  std::optional<shadow::CityAtlasManifest> atlas_;
  std::vector<std::vector<std::size_t>> units_of_tile_;  // indices into atlas_->units
  std::vector<std::pair<long long, std::size_t>> grid_;  // (cell key, tile), sorted by key
  Eigen::AlignedBox3d bounds_;
  std::size_t reference_tile_ = 0;
  std::unique_ptr<Proj> proj_;

  mutable std::mutex mutex_;
  mutable std::condition_variable released_;
  mutable std::vector<std::unique_ptr<Slot>> slots_;
  mutable std::list<std::size_t> lru_;  // front: most recently used, tiles held by the cache
  mutable std::size_t live_ = 0, opening_ = 0, peak_ = 0, opens_ = 0;
};

/// A city seen from the topocentric (east-north-up) frame of one of its tiles, the frame
/// missions across a city are planned in (docs/city.md, "Planning on a city"): lattice lengths,
/// the altitude band and the energy model need true metres, and a projected CRS is off by its
/// scale factor (2.5e-4 in Berlin's EPSG:25833) and its heights are not along the frame's up.
///
/// A point p of the frame goes to the tile whose square holds its CRS position (a quadratic
/// frame -> CRS fit per tile, found through a fit over the whole city and refined once), and is
/// answered by that tile's LocalEnvironment at frame -> tile(p): an exact rigid map between
/// two topocentric frames, fitted to PROJ per tile. In the frame tile itself p is used as is,
/// so a mission inside the frame tile's square sees exactly what the tile's bundle answers.
/// Pose orientations are not turned between frames (the frames of tiles 6 km apart differ by
/// 1e-3 rad). bounds(): the box of the tiles' squares in the frame (corners at the city's
/// lowest height and at its highest roof plus the air the import mapped above the roofs, read
/// off the frame tile's octree), intersected with `box` when given (the planning box).
class CityMissionEnvironment final : public shadow::Environment {
 public:
  /// Fits every tile's conversions to PROJ, once, here; opens the frame tile. Throws CrsError when
  /// a fit is farther than kMaxConversionErrorM (frame -> tile) or 1 cm (frame -> CRS) from PROJ's,
  /// RangeError for a frame tile out of range or a box that misses the city.
  CityMissionEnvironment(std::shared_ptr<const CityEnvironment> city, std::size_t frame_tile,
                         std::optional<Eigen::AlignedBox3d> box = std::nullopt);
  ~CityMissionEnvironment() override;

  Eigen::AlignedBox3d bounds() const override { return bounds_; }
  shadow::Occupancy occupancy(const Eigen::Vector3d& p) const override;
  double clearance(const Eigen::Vector3d& p) const override;
  bool sunlit(const Eigen::Vector3d& p, shadow::UtcTime t) const override;
  double solar_power(const shadow::Pose& pose, shadow::UtcTime t) const override;
  /// The frame tile's sun (direction in the frame).
  shadow::SunPosition sun(shadow::UtcTime t) const override;
  std::vector<shadow::Occupancy> occupancy_batch(
      const std::vector<Eigen::Vector3d>& points) const override;
  std::vector<bool> sunlit_batch(const std::vector<Eigen::Vector3d>& points,
                                 shadow::UtcTime t) const override;

  const CityEnvironment& city() const { return *city_; }
  std::size_t frame_tile() const { return frame_tile_; }
  /// The frame's origin (the frame tile's origin).
  const mapping::GeoPoint& origin() const;
  /// City CRS -> frame (PROJ).
  Eigen::Vector3d from_crs(const Eigen::Vector3d& crs) const;
  /// Frame -> city CRS (the fits, within 1 cm of PROJ); nullopt outside every tile.
  std::optional<Eigen::Vector3d> to_crs(const Eigen::Vector3d& p) const;
  /// The same city and frame with another planning box (e.g. for plots around a path).
  std::shared_ptr<const CityMissionEnvironment> with_box(const Eigen::AlignedBox3d& box) const;

 private:
  struct Fits;
  struct Routed {
    std::size_t tile;  // npos: in no tile
    Eigen::Vector3d local;
  };
  Routed route(const Eigen::Vector3d& p) const;
  CityMissionEnvironment(std::shared_ptr<const CityEnvironment> city, std::size_t frame_tile,
                         std::shared_ptr<const Fits> fits, const Eigen::AlignedBox3d& bounds);

  std::shared_ptr<const CityEnvironment> city_;
  std::size_t frame_tile_ = 0;
  std::shared_ptr<const Fits> fits_;
  Eigen::AlignedBox3d bounds_;
  // The tile route() last found (a hint for its fast path; any value is valid, so relaxed
  // loads and stores are enough when several threads share this environment).
  mutable std::atomic<std::size_t> last_tile_{0};
};

/// Why a flight from `departure` lasting up to `horizon_s` (0: the departure only) cannot be
/// answered by the city's atlas: it leaves the atlas's time range (first slot - step/2 ..
/// last slot + step/2), where no unit answers and each tile would fall back to its first
/// unit's shadows. nullopt when it can, or when the city has no atlas.
std::optional<std::string> atlas_time_problem(const CityEnvironment& city,
                                              shadow::UtcTime departure, double horizon_s);

/// CityServices::mission_frame for `helio serve CITY` (docs/protocol.md, "plan on a city"):
/// a mission is planned in the frame of its start's tile, cut to the box of start and goal
/// grown by the margin. One CityMissionEnvironment per frame tile is made on first use (its
/// PROJ fits) and kept; each request gets its own box of it. Throws InputError for a point in
/// no tile or a flight outside the atlas's hours.
server::MissionFrameFactory city_mission_frames(std::shared_ptr<const CityEnvironment> city);

}  // namespace helio::app
