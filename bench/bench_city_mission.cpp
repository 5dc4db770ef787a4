// Missions across a tiled city (docs/performance.md, "Missions across a city"): one mission on
// a CityMissionEnvironment (app/city_environment.hpp) planned by each planner on one lattice,
// reporting lattice build and search wall time, expansions, lattice nodes and peak RSS
// (getrusage). The mission runs corner to corner of the city (the centres of the tiles nearest
// the south-west and north-east corners of its box) or, with --region M, corner to corner of
// an M x M square about the city's middle tile, the planning box being that square.
//
//   build/bench/bench_city_mission --city /tmp/monaco_city [--atlas DIR] [--region 1000]
//       [--resolution 2] [--band 40,120] [--margin 200] [--departure 2024-06-21T10:00:00Z]
//       [--planners energy_optimal,astar] [--max-open-tiles 16] [--speed 12]
//       [--time-model static|exact] [--battery J] [--max-flight-time S]
//
// Heights: start and goal at the middle of the band above their tile's origin (its ground).
#include "helio/app/city_environment.hpp"
#include "helio/planning/plan.hpp"
#include "helio/shadow/time.hpp"

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

namespace {

using namespace helio;
using Clock = std::chrono::steady_clock;

struct Options {
  std::string city, atlas, departure = "2024-06-21T10:00:00Z", planners = "energy_optimal,astar";
  double resolution = 2, z_min = 40, z_max = 120, region = 0, margin = 0;
  std::size_t max_open_tiles = 16;
  double speed = 12;  // m/s; slower: longer flights over the same box
  std::string time_model = "static";
  double battery_j = 1e7;        // the search, not the battery, is measured (Static)
  double max_flight_time_s = 0;  // the Exact model's horizon (0: from the battery)
};

double peak_rss_mib() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_maxrss) / 1024.0;  // Linux: kilobytes
}

double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  for (std::string item; std::getline(in, item, ',');) out.push_back(item);
  return out;
}

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i], v = argv[i + 1];
    if (k == "--city")
      o.city = v;
    else if (k == "--atlas")
      o.atlas = v;
    else if (k == "--departure")
      o.departure = v;
    else if (k == "--planners")
      o.planners = v;
    else if (k == "--resolution")
      o.resolution = std::stod(v);
    else if (k == "--region")
      o.region = std::stod(v);
    else if (k == "--margin")
      o.margin = std::stod(v);
    else if (k == "--max-open-tiles")
      o.max_open_tiles = std::stoul(v);
    else if (k == "--speed")
      o.speed = std::stod(v);
    else if (k == "--time-model")
      o.time_model = v;
    else if (k == "--battery")
      o.battery_j = std::stod(v);
    else if (k == "--max-flight-time")
      o.max_flight_time_s = std::stod(v);
    else if (k == "--band") {
      const auto b = split(v);
      if (b.size() != 2) throw std::runtime_error("--band: give ZMIN,ZMAX");
      o.z_min = std::stod(b[0]);
      o.z_max = std::stod(b[1]);
    } else {
      throw std::runtime_error("unknown option " + k);
    }
  }
  if (o.city.empty()) throw std::runtime_error("--city DIR is required");
  if (o.time_model != "static" && o.time_model != "exact")
    throw std::runtime_error("--time-model: static or exact");
  return o;
}

/// An environment seen through a smaller box (the baseline: the frame tile's own
/// LocalEnvironment over the same planning box, so both lattices have the same nodes).
class Boxed final : public shadow::Environment {
 public:
  Boxed(std::shared_ptr<const shadow::Environment> env, const Eigen::AlignedBox3d& box)
      : env_(std::move(env)), box_(env_->bounds().intersection(box)) {}
  Eigen::AlignedBox3d bounds() const override { return box_; }
  shadow::Occupancy occupancy(const Eigen::Vector3d& p) const override {
    return env_->occupancy(p);
  }
  double clearance(const Eigen::Vector3d& p) const override { return env_->clearance(p); }
  bool sunlit(const Eigen::Vector3d& p, shadow::UtcTime t) const override {
    return env_->sunlit(p, t);
  }
  double solar_power(const shadow::Pose& pose, shadow::UtcTime t) const override {
    return env_->solar_power(pose, t);
  }
  shadow::SunPosition sun(shadow::UtcTime t) const override { return env_->sun(t); }
  std::vector<bool> sunlit_batch(const std::vector<Eigen::Vector3d>& p,
                                 shadow::UtcTime t) const override {
    return env_->sunlit_batch(p, t);
  }

 private:
  std::shared_ptr<const shadow::Environment> env_;
  Eigen::AlignedBox3d box_;
};

/// Builds the lattice over env and plans with each planner; prints one row each.
int plan_rows(const char* label, const shadow::Environment& env, planning::PlanRequest req,
              const std::vector<std::string>& planners, const app::CityEnvironment& city) {
  const auto t_lattice = Clock::now();
  const planning::Lattice lattice(env, planning::lattice_spec_for(req));
  std::printf("[%s] lattice: %u nodes (%d x %d x %d), %.2f s, peak RSS %.0f MiB, tile opens %zu\n",
              label, lattice.size(), lattice.nx(), lattice.ny(), lattice.nz(), since(t_lattice),
              peak_rss_mib(), city.tile_opens());
  int rc = 0;
  for (const std::string& p : planners) {
    req.planner = p;
    const auto t0 = Clock::now();
    const planning::PlanResult r = planning::plan(env, lattice, req);
    std::printf(
        "[%s] %-15s %-10s wall %.2f s (search %.0f ms), %zu expansions (%.2f us each), "
        "length %.3f m, flight %.0f s, net energy %.3f J, feasible %s, peak RSS %.0f MiB, "
        "tile opens %zu\n",
        label, p.c_str(), planning::to_string(r.status), since(t0), r.planning_time_ms,
        r.nodes_expanded,
        1e3 * r.planning_time_ms / double(std::max<std::size_t>(1, r.nodes_expanded)),
        r.metrics.path_length_m, r.metrics.flight_time_s, r.metrics.net_energy_j,
        r.metrics.feasible ? "yes" : "no", peak_rss_mib(), city.tile_opens());
    if (r.status != planning::PlanStatus::Found) rc = 1;
  }
  return rc;
}

/// The tile whose square's centre is nearest to q.
std::size_t nearest_tile(const mapping::CityManifest& m, const Eigen::Vector2d& q) {
  std::size_t best = 0;
  for (std::size_t i = 0; i < m.tiles.size(); ++i)
    if ((m.tiles[i].bounds.center() - q).squaredNorm() <
        (m.tiles[best].bounds.center() - q).squaredNorm())
      best = i;
  return best;
}

int run(const Options& o) {
  const auto t_open = Clock::now();
  app::CityEnvironmentOptions co;
  co.use.departure = shadow::parse_iso8601(o.departure);
  co.max_open_tiles = o.max_open_tiles;
  auto city = std::make_shared<const app::CityEnvironment>(o.city, o.atlas, co);
  const mapping::CityManifest& m = city->manifest();
  const Eigen::AlignedBox3d cb = city->bounds();
  const double mid = 0.5 * (o.z_min + o.z_max);
  Eigen::Vector3d s_crs, g_crs;
  if (o.region > 0) {
    const auto& t = m.tiles[nearest_tile(m, cb.center().head<2>())];
    const Eigen::Vector2d c = t.bounds.center(), d = Eigen::Vector2d::Constant(o.region / 2 - 10);
    s_crs << c - d, t.origin.h_m + mid;
    g_crs << c + d, t.origin.h_m + mid;
  } else {
    const auto& ts = m.tiles[nearest_tile(m, cb.min().head<2>())];
    const auto& tg = m.tiles[nearest_tile(m, cb.max().head<2>())];
    s_crs << ts.bounds.center(), ts.origin.h_m + mid;
    g_crs << tg.bounds.center(), tg.origin.h_m + mid;
  }
  const std::size_t frame = *city->tile_at(s_crs.x(), s_crs.y());
  auto env = std::make_shared<const app::CityMissionEnvironment>(city, frame);
  const Eigen::Vector3d s = env->from_crs(s_crs), g = env->from_crs(g_crs);
  const double pad = o.region > 0 ? 10 : o.margin;
  if (o.region > 0 || o.margin > 0) {
    constexpr double kInf = std::numeric_limits<double>::infinity();
    Eigen::AlignedBox3d box;
    box.extend(s);
    box.extend(g);
    box.min() -= Eigen::Vector3d(pad, pad, 0);
    box.max() += Eigen::Vector3d(pad, pad, 0);
    box.min().z() = -kInf;
    box.max().z() = kInf;
    env = env->with_box(box);
  }
  const double open_s = since(t_open);

  planning::PlanRequest req;
  req.start = s;
  req.goal = g;
  req.departure = co.use.departure.value();
  req.vehicle.z_min_m = o.z_min;
  req.vehicle.z_max_m = o.z_max;
  req.vehicle.battery_capacity_j = o.battery_j;
  req.vehicle.speed_mps = o.speed;
  req.resolution_m = o.resolution;
  req.time_model =
      o.time_model == "exact" ? planning::TimeModel::Exact : planning::TimeModel::Static;
  req.limits.max_planning_time_s = 600;
  req.limits.max_flight_time_s = o.max_flight_time_s;
  const Eigen::AlignedBox3d b = env->bounds();
  std::printf(
      "city %s: %zu tiles, %s; frame tile %s; box %.0f x %.0f m; mission %.0f m "
      "(straight line), resolution %.1f m, band %.0f..%.0f m\n",
      o.city.c_str(), m.tiles.size(), m.crs.c_str(), m.tiles[frame].id.c_str(), b.sizes().x(),
      b.sizes().y(), (g - s).norm(), o.resolution, o.z_min, o.z_max);
  std::printf("open + fits: %.2f s, peak RSS %.0f MiB\n", open_s, peak_rss_mib());
  const auto planners = split(o.planners);
  int rc = plan_rows("city", *env, req, planners, *city);
  // Baseline in the same run: a region inside the frame tile's square, on its own bundle.
  if (o.region > 0 && o.region + 20 <= m.tile_size_m) {
    const Boxed single(city->tile_environment(frame, req.departure), env->bounds());
    rc |= plan_rows("bundle", single, req, planners, *city);
  }
  return rc;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(parse(argc, argv));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_city_mission: %s\n", e.what());
    return 2;
  }
}
