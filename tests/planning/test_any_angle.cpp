// Any-angle post-processing (any_angle.hpp): the dynamic program against brute force over
// every subsequence of short walks, its numbers against evaluate_path (the evaluation plan()
// reports), and on 100 random prism scenes the claim of docs/planning.md: no feasible path of
// any planner of the --compare set has less net energy than energy_optimal, or a shorter flight
// time than time_optimal, by more than 0.5 %.
#include "helio/planning/any_angle.hpp"
#include "helio/planning/astar.hpp"
#include "helio/planning/energy_planners.hpp"
#include "helio/planning/plan.hpp"
#include "helio/planning/prism_scene.hpp"
#include "helio/planning/scenario.hpp"
#include "planning/grid_env.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

using namespace helio::planning;
using helio::planning::test::GridEnv;

namespace {

constexpr double kRelTol = 1e-9;
constexpr double kMargin = 0.005;  // the 0.5 %

std::vector<Eigen::Vector3d> positions(const Lattice& lat, const std::vector<std::uint32_t>& w) {
  std::vector<Eigen::Vector3d> p;
  for (auto v : w) p.push_back(lat.position(v));
  return p;
}

/// A random walk of `moves` lattice moves from a random free node (nodes may repeat).
std::vector<std::uint32_t> random_walk(const Lattice& lat, std::mt19937& rng, int moves) {
  std::vector<std::uint32_t> free_nodes;
  for (std::uint32_t v = 0; v < lat.size(); ++v)
    if (lat.free(v) && lat.move_mask(v)) free_nodes.push_back(v);
  if (free_nodes.empty()) return {};
  std::vector<std::uint32_t> walk{free_nodes[rng() % free_nodes.size()]};
  for (int k = 0; k < moves; ++k) {
    const std::uint32_t mask = lat.move_mask(walk.back());
    if (!mask) break;
    // A biased direction (mostly onward) so that shortcuts exist; any allowed move otherwise.
    std::vector<int> options;
    for (int m = 0; m < 26; ++m)
      if (mask & (1u << m)) options.push_back(m);
    const int m = options[rng() % options.size()];
    walk.push_back(static_cast<std::uint32_t>(std::int64_t(walk.back()) + lat.offset(m)));
  }
  return walk;
}

/// Brute force: every subsequence keeping the first and last index whose consecutive kept
/// indices are adjacent in the walk or in line of sight, evaluated by evaluate_path.
struct Brute {
  bool any = false;
  double best_battery = -INFINITY, min_time = INFINITY;
};
Brute brute_force(const GridEnv& env, const Lattice& lat, const VehicleParams& vp,
                  const std::vector<std::uint32_t>& walk, double piece) {
  Brute b;
  const std::size_t n = walk.size(), inner = n - 2;
  for (std::uint32_t subset = 0; subset < (1u << inner); ++subset) {
    std::vector<std::uint32_t> kept{walk[0]};
    std::size_t last = 0;
    bool ok = true;
    for (std::size_t i = 1; i < n && ok; ++i) {
      if (i < n - 1 && !(subset & (1u << (i - 1)))) continue;
      ok = i == last + 1 || lat.line_of_sight(walk[last], walk[i]);
      kept.push_back(walk[i]);
      last = i;
    }
    if (!ok) continue;
    const auto m = evaluate_path(env, vp, positions(lat, kept), {0}, piece, nullptr);
    if (!m.feasible) continue;
    b.any = true;
    b.best_battery = std::max(b.best_battery, m.battery_final_j);
    b.min_time = std::min(b.min_time, m.flight_time_s);
  }
  return b;
}

bool near(double x, double ref) { return std::abs(x - ref) <= kRelTol * (1 + std::abs(ref)); }

}  // namespace

// 300 short random walks (up to 13 nodes, so up to 2^11 subsequences) on random 7 x 7 x 3
// lattices with random obstacles and per-cell shadows (time-invariant), batteries from ample to
// binding and panels from weak (every piece costs) to strong (harvest beats consumption, the
// clamp acts): the DP's optimum equals the brute force's, for energy and for time.
TEST(AnyAngle, DpMatchesBruteForceOverAllSubsequences) {
  std::mt19937 rng(20261222);
  int compared = 0, infeasible = 0;
  for (int trial = 0; trial < 300; ++trial) {
    GridEnv env(7, 7, 3, 1.0, 2.0);
    env.randomise(rng, 0.15, 0.5);
    const Lattice lat(env, LatticeSpec{1.0, 0.0, 2.0, 4.0});
    const auto walk = random_walk(lat, rng, 3 + int(rng() % 10));
    if (walk.size() < 3) continue;
    VehicleParams vp;
    std::uniform_real_distribution<double> u(0, 1);
    vp.panel.irradiance_w_m2 = u(rng) < 0.3 ? 1200 : 380;  // 72 W beats every phase
    vp.battery_capacity_j = 10 + 30 * u(rng);
    vp.battery_min_j = vp.battery_capacity_j * 0.8 * u(rng);
    vp.battery_initial_j = vp.battery_capacity_j * (0.85 + 0.15 * u(rng));
    const double piece = evaluation_piece_m(lat.resolution());
    const SegmentEvaluator eval(env, vp, {0}, piece);
    const Brute b = brute_force(env, lat, vp, walk, piece);
    for (auto obj : {AnyAngleObjective::Energy, AnyAngleObjective::Time}) {
      const AnyAnglePath dp = best_line_of_sight_subsequence(lat, walk, eval, obj);
      ASSERT_EQ(dp.feasible, b.any) << "trial " << trial;
      if (!b.any) {
        ++infeasible;
        continue;
      }
      ++compared;
      ASSERT_EQ(dp.kept.front(), 0u);
      ASSERT_EQ(dp.kept.back(), walk.size() - 1);
      if (obj == AnyAngleObjective::Energy)
        EXPECT_TRUE(near(dp.end.battery_j, b.best_battery))
            << "trial " << trial << ": " << dp.end.battery_j << " vs " << b.best_battery;
      else
        EXPECT_TRUE(near(dp.end.time_s, b.min_time))
            << "trial " << trial << ": " << dp.end.time_s << " vs " << b.min_time;
    }
  }
  EXPECT_GT(compared, 300);
  EXPECT_GT(infeasible, 10);  // the floor binds on some walks
}

// The DP's state at the goal is evaluate_path's on the kept vertices, to the last bit, with
// shadows that change during the flight (the time each piece is flown matters); and plan()
// reports for energy_optimal and time_optimal exactly what SegmentEvaluator computes on the
// vertices it returns (the same piece rule).
TEST(AnyAngle, PlanReportsTheNumbersTheDpComputed) {
  std::mt19937 rng(7);
  int checked = 0;
  for (int trial = 0; trial < 40; ++trial) {
    GridEnv env(12, 9, 3, 2.0, 4.0, 4, 0.4);  // four shadow slots of 0.4 s
    env.randomise(rng, 0.1, 0.5);
    PlanRequest req;
    req.resolution_m = 2.0;
    req.vehicle.z_min_m = 4.0;
    req.vehicle.z_max_m = 8.0;
    const Lattice lat(env, lattice_spec_for(req));
    const auto walk = random_walk(lat, rng, 25);
    if (walk.size() < 3) continue;
    req.start = lat.position(walk.front());
    req.goal = lat.position(walk.back());
    const double piece = evaluation_piece_m(lat.resolution());
    const SegmentEvaluator eval(env, req.vehicle, req.departure, piece);
    for (auto obj : {AnyAngleObjective::Energy, AnyAngleObjective::Time}) {
      const AnyAnglePath dp = best_line_of_sight_subsequence(lat, walk, eval, obj);
      if (!dp.feasible) continue;
      std::vector<std::uint32_t> kept;
      for (auto i : dp.kept) kept.push_back(walk[i]);
      const auto m =
          evaluate_path(env, req.vehicle, positions(lat, kept), req.departure, piece, nullptr);
      EXPECT_TRUE(m.feasible);
      EXPECT_EQ(m.battery_final_j, dp.end.battery_j);
      EXPECT_EQ(m.flight_time_s, dp.end.time_s);
      ++checked;
    }
    for (const char* planner : {"energy_optimal", "time_optimal"}) {
      req.planner = planner;
      const PlanResult res = plan(env, lat, req);
      if (res.status != PlanStatus::Found) continue;
      std::vector<Eigen::Vector3d> v;
      for (const auto& w : res.path) v.push_back(w.position);
      FlightState s;
      EXPECT_EQ(eval.fly_path(v, s), res.metrics.feasible);
      if (!res.metrics.feasible) continue;
      EXPECT_EQ(s.battery_j, res.metrics.battery_final_j) << planner;
      EXPECT_EQ(s.time_s, res.metrics.flight_time_s) << planner;
      ++checked;
    }
  }
  EXPECT_GT(checked, 60);
}

// With shadows that change during the flight the DP's one label per index is a heuristic, but
// the lattice walk is a candidate: choose_any_angle is never worse than the walk, for energy
// and for time, on random walks (each checked with evaluate_path).
TEST(AnyAngle, NeverWorseThanTheWalkWithTimeDependentShadows) {
  std::mt19937 rng(11);
  for (int trial = 0; trial < 60; ++trial) {
    GridEnv env(10, 10, 3, 2.0, 4.0, 6, 0.3);
    env.randomise(rng, 0.1, 0.5);
    const Lattice lat(env, LatticeSpec{2.0, 0.0, 4.0, 8.0});
    const auto walk = random_walk(lat, rng, 30);
    if (walk.size() < 3) continue;
    VehicleParams vp;
    vp.battery_capacity_j = 60;
    vp.battery_min_j = 10;
    const double piece = evaluation_piece_m(lat.resolution());
    const SegmentEvaluator eval(env, vp, {0}, piece);
    const auto walk_m = evaluate_path(env, vp, positions(lat, walk), {0}, piece, nullptr);
    for (auto obj : {AnyAngleObjective::Energy, AnyAngleObjective::Time}) {
      const AnyAngleChoice c =
          choose_any_angle(lat, any_angle_candidates(lat, {walk}, eval), eval, obj);
      const auto m = evaluate_path(env, vp, positions(lat, c.nodes), {0}, piece, nullptr);
      EXPECT_EQ(m.feasible, c.feasible);
      if (!walk_m.feasible) continue;
      ASSERT_TRUE(c.feasible) << "trial " << trial;
      if (obj == AnyAngleObjective::Energy)
        EXPECT_GE(m.battery_final_j, walk_m.battery_final_j) << "trial " << trial;
      else
        EXPECT_LE(m.flight_time_s, walk_m.flight_time_s) << "trial " << trial;
    }
  }
}

namespace {

/// A random city block at 2 m: 100 x 70 m ... 180 x 130 m, 3 to 9 prisms up to 40 m high (some
/// above the band) with faces on lattice cell faces (multiples of 2 m; tops half a layer above
/// a layer), so that the lattice's free cells are the free space; a low sun from a random
/// azimuth (long shadows); band 8..32 m.
struct RandomScene {
  PrismSceneConfig cfg;
  PlanRequest req;
};

RandomScene random_scene(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  auto cells = [&](double lo, double hi) {
    return 2.0 * std::floor((lo + (hi - lo) * u(rng)) / 2);
  };
  RandomScene s;
  const double w = cells(100, 180), h = cells(70, 130);
  s.cfg.bounds = Eigen::AlignedBox3d(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(w, h, 40));
  const int count = 3 + int(rng() % 7);
  for (int k = 0; k < count; ++k) {
    const double x = cells(0, w), y = cells(0, h), sx = 2 * cells(4, 20), sy = 2 * cells(4, 20);
    const double top = 9 + 2 * std::floor(15 * u(rng));  // 9, 11, ..., 37 m: cell faces
    s.cfg.prisms.emplace_back(Eigen::Vector3d(x - sx / 2, y - sy / 2, 0),
                              Eigen::Vector3d(x + sx / 2, y + sy / 2, top));
  }
  const double az = 2 * M_PI * u(rng), el = (15 + 40 * u(rng)) * M_PI / 180;
  s.cfg.sun_direction =
      Eigen::Vector3d(std::sin(az) * std::cos(el), std::cos(az) * std::cos(el), std::sin(el));
  s.req.resolution_m = 2;
  s.req.vehicle.z_min_m = 8;
  s.req.vehicle.z_max_m = 32;
  s.req.limits.sampling_time_s = 0.1;
  s.req.limits.max_planning_time_s = 20;
  return s;
}

/// Start and goal: random free nodes at least half the map's diagonal apart, and a battery
/// between "the shortest path in full shade is affordable" and "only sunny or short paths
/// are" (net cost per metre 0.6 J in sun, 2.5 J in shade). False when no such pair exists.
bool pick_mission(const Lattice& lat, std::mt19937& rng, RandomScene& s) {
  std::vector<std::uint32_t> free_nodes;
  for (std::uint32_t v = 0; v < lat.size(); ++v)
    if (lat.free(v)) free_nodes.push_back(v);
  const double diag = s.cfg.bounds.sizes().head<2>().norm();
  ShortestPathSearch sp(lat);
  for (int attempt = 0; attempt < 50 && !free_nodes.empty(); ++attempt) {
    const auto a = free_nodes[rng() % free_nodes.size()];
    const auto b = free_nodes[rng() % free_nodes.size()];
    if ((lat.position(a) - lat.position(b)).norm() < diag / 2) continue;
    const GridPath gp = sp.run(a, b);
    if (!gp.found) continue;
    s.req.start = lat.position(a);
    s.req.goal = lat.position(b);
    std::uniform_real_distribution<double> u(0.25, 1.3);
    s.req.vehicle.battery_min_j = 50;
    s.req.vehicle.battery_capacity_j = 50 + u(rng) * 2.5 * gp.cost_m;
    return true;
  }
  return false;
}

}  // namespace

// The test on 100 random scenes (mixed sun and shade, batteries that sometimes bind):
// among the planners `helio plan --compare` runs, no feasible path has less net energy than
// energy_optimal's, or a shorter flight time than time_optimal's, by more than 0.5 %; and
// energy_optimal (time_optimal) is feasible whenever any planner's path is. RRT and RRT* get
// 0.1 s each. The net energy is the battery spent (no clamp here: every phase draws more
// than the panel gives), so it is what energy_optimal minimises.
TEST(AnyAngle, EnergyAndTimeOptimalWinTheCompareTableOnRandomScenes) {
  std::mt19937 rng(14032026);
  int scenes = 0, binding = 0, improved = 0;
  while (scenes < 100) {
    RandomScene s = random_scene(rng);
    const PrismScene env(s.cfg);
    const Lattice lat(env, lattice_spec_for(s.req));
    if (!pick_mission(lat, rng, s)) continue;
    ++scenes;
    std::map<std::string, PlanResult> by;
    for (const auto& name : applicable_planners(s.req)) {
      auto q = s.req;
      q.planner = name;
      by[name] = plan(env, lat, q);
    }
    const PlanResult& e = by["energy_optimal"];
    const PlanResult& t = by["time_optimal"];
    bool any_feasible = false;
    for (const auto& [name, r] : by) {
      if (r.status != PlanStatus::Found || !r.metrics.feasible) continue;
      any_feasible = true;
      ASSERT_EQ(e.status, PlanStatus::Found) << "scene " << scenes << ": " << name;
      ASSERT_TRUE(e.metrics.feasible) << "scene " << scenes << ": " << name;
      ASSERT_EQ(t.status, PlanStatus::Found) << "scene " << scenes << ": " << name;
      ASSERT_TRUE(t.metrics.feasible) << "scene " << scenes << ": " << name;
      EXPECT_GE(r.metrics.net_energy_j, e.metrics.net_energy_j * (1 - kMargin))
          << "scene " << scenes << ": " << name << " " << r.metrics.net_energy_j
          << " J vs energy_optimal " << e.metrics.net_energy_j << " J";
      EXPECT_GE(r.metrics.flight_time_s, t.metrics.flight_time_s * (1 - kMargin))
          << "scene " << scenes << ": " << name << " " << r.metrics.flight_time_s
          << " s vs time_optimal " << t.metrics.flight_time_s << " s";
    }
    if (!any_feasible) continue;
    // The lattice optimum is one candidate: never worse than it.
    auto cfg = EnergySearchConfig{};
    cfg.vehicle = s.req.vehicle;
    const auto walk = energy_optimal(lat, env, *lat.nearest_node(s.req.start),
                                     *lat.nearest_node(s.req.goal), cfg);
    if (walk.outcome == SearchOutcome::Found) {
      const auto m = evaluate_path(env, s.req.vehicle, positions(lat, walk.nodes), {0},
                                   evaluation_piece_m(lat.resolution()), nullptr);
      EXPECT_GE(e.metrics.battery_final_j,
                m.battery_final_j - 1e-9 * cfg.vehicle.battery_capacity_j);
      if (e.metrics.battery_final_j > m.battery_final_j + 1e-6) ++improved;
    } else {
      ++binding;  // only an any-angle path is feasible
    }
    if (by["astar"].status == PlanStatus::Found && !by["astar"].metrics.feasible) ++binding;
  }
  std::printf("random scenes: %d, floor binds in %d, any-angle beats the lattice in %d\n", scenes,
              binding, improved);
  EXPECT_GT(binding, 5);
  EXPECT_GT(improved, 50);
}

// docs/planning.md's bounds against the continuous optimum in open space with uniform sun: a
// 26-connected lattice walk is at most sqrt(4 - 2 sqrt 2) = 1.0824 times the straight flight
// in time (and in energy, every phase's net power being positive), because the phase model
// splits into a horizontal part (2D octile against Euclidean) and a vertical part the lattice
// flies exactly; in length at most 1.1281 (3D octile against Euclidean, maximum near the
// direction (1, sqrt 2 - 1, 0.318)). The any-angle step flies the straight segment there, so
// energy_optimal and time_optimal return two vertices with the straight flight's numbers.
TEST(AnyAngle, OpenSpaceBoundsAndStraightFlight) {
  const double time_ratio = std::sqrt(4 - 2 * std::sqrt(2.0));
  double worst_length = 0;
  for (int b = 0; b <= 60; ++b)
    for (int c = 0; c <= b; ++c) {
      const double octile = octile_cells(60, b, c), euclid = std::sqrt(3600.0 + b * b + c * c);
      worst_length = std::max(worst_length, octile / euclid);
    }
  EXPECT_LE(worst_length, 1.12810);
  EXPECT_GT(worst_length, 1.127);

  PrismSceneConfig open;
  open.bounds = Eigen::AlignedBox3d(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(200, 200, 60));
  const PrismScene env(open);  // no prisms, sun overhead: every point lit
  PlanRequest req;
  req.resolution_m = 5;
  req.vehicle.z_min_m = 10;
  req.vehicle.z_max_m = 50;
  const Lattice lat(env, lattice_spec_for(req));
  std::mt19937 rng(3);
  double worst_time = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const auto a = std::uint32_t(rng() % lat.size()), b = std::uint32_t(rng() % lat.size());
    if (a == b) continue;
    req.start = lat.position(a);
    req.goal = lat.position(b);
    const auto straight = evaluate_path(env, req.vehicle, {req.start, req.goal}, {0},
                                        evaluation_piece_m(req.resolution_m), nullptr);
    EnergySearchConfig cfg;
    cfg.vehicle = req.vehicle;
    const auto walk = time_optimal(lat, env, a, b, cfg);
    ASSERT_EQ(walk.outcome, SearchOutcome::Found);
    const double ratio = walk.times_s.back() / straight.flight_time_s;
    EXPECT_LE(ratio, time_ratio + 1e-12);
    worst_time = std::max(worst_time, ratio);
    for (const char* planner : {"energy_optimal", "time_optimal"}) {
      req.planner = planner;
      const PlanResult res = plan(env, lat, req);
      ASSERT_EQ(res.status, PlanStatus::Found);
      EXPECT_EQ(res.path.size(), 2u) << planner;
      EXPECT_TRUE(near(res.metrics.flight_time_s, straight.flight_time_s)) << planner;
      EXPECT_TRUE(near(res.metrics.net_energy_j, straight.net_energy_j)) << planner;
    }
  }
  EXPECT_GT(worst_time, 1.03);  // the bound is approached, not vacuous
}
