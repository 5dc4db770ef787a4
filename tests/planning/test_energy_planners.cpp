// Energy-optimal and time-optimal planners against brute-force solvers on random small
// lattices with random shadows (per cell, and per cell and time slot), negative edge costs
// (harvest > consumption) and the battery clamp.
//
// Brute forces (written independently of the library):
//  * layered(): Bellman-Ford over the full state (node, exact time as counts of each move
//    duration) layer by layer in the number of moves, no ordering, no heuristic; within one
//    (node, time) only the largest battery is kept (valid since b -> min(cap, b - c) is
//    monotone); the exhaustive walk enumeration below checks even that step.
//  * value_iteration(): for time-invariant scenes, best battery per node over walks of any
//    length, iterated to the fixed point.
//  * exhaustive(): every walk up to the horizon, no dominance at all (tiny lattices).
#include "helio/planning/energy_planners.hpp"
#include "helio/planning/plan.hpp"
#include "planning/grid_env.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <map>
#include <random>

using namespace helio::planning;
using helio::planning::test::GridEnv;

namespace {

struct Instance {
  int nx = 0, ny = 0, nz = 0;
  double r = 1.0, z0 = 2.0;
  VehicleParams p;
  double horizon = 7.3;
};

bool allowed(const GridEnv& env, const Instance& in, int i, int j, int k, int dx, int dy, int dz) {
  for (int a = 0; a <= 1; ++a)
    for (int b = 0; b <= 1; ++b)
      for (int c = 0; c <= 1; ++c) {
        const int x = i + a * dx, y = j + b * dy, z = k + c * dz;
        if (x < 0 || y < 0 || z < 0 || x >= in.nx || y >= in.ny || z >= in.nz) return false;
        if (env.is_occupied(x, y, z)) return false;
      }
  return true;
}

/// Counts: [straight horizontal, diagonal horizontal, up, down].
using Counts = std::array<int, 4>;

double time_of(const Instance& in, const Counts& c) {
  return c[0] * in.r / in.p.speed_mps + c[1] * std::sqrt(2.0) * in.r / in.p.speed_mps +
         c[2] * in.r / in.p.climb_rate_mps + c[3] * in.r / in.p.descent_rate_mps;
}

struct Brute {
  double best_battery = -INFINITY;  // energy-optimal
  double min_time = INFINITY;       // time-optimal
};

struct Stepper {
  const GridEnv& env;
  const Instance& in;
  double power(int i, int j, int k, double t) const {
    const Eigen::Vector3d p((i + 0.5) * in.r, (j + 0.5) * in.r, in.z0 + k * in.r);
    return env.sunlit(p, {t}) ? in.p.constant_solar_power_w() : 0.0;
  }
  /// Battery after a move, or NaN if it breaks the floor. Report eqs. by hand:
  /// consumed = P_cruise dh / v + P_up up / v_up + P_down down / v_down.
  double step(double b, int i, int j, int k, int dx, int dy, int dz, double t0, double t1) const {
    const double dh = in.r * std::sqrt(double(dx * dx + dy * dy));
    const double up = dz > 0 ? in.r : 0, down = dz < 0 ? in.r : 0;
    const double used = in.p.power_cruise_w * dh / in.p.speed_mps +
                        in.p.power_climb_w * up / in.p.climb_rate_mps +
                        in.p.power_descent_w * down / in.p.descent_rate_mps;
    const double gain = 0.5 * (t1 - t0) * (power(i, j, k, t0) + power(i + dx, j + dy, k + dz, t1));
    const double nb = std::min(in.p.battery_capacity_j, b - used + gain);
    return nb < in.p.battery_min_j ? NAN : nb;
  }
};

Brute layered(const GridEnv& env, const Instance& in, int s, int g) {
  Stepper st{env, in};
  Brute out;
  std::map<std::pair<int, Counts>, double> cur, next;
  cur[{s, Counts{0, 0, 0, 0}}] = in.p.initial_battery_j();
  while (!cur.empty()) {
    next.clear();
    for (const auto& [state, b] : cur) {
      const auto& [u, c] = state;
      const double t = time_of(in, c);
      if (u == g) {
        out.best_battery = std::max(out.best_battery, b);
        out.min_time = std::min(out.min_time, t);
      }
      const int i = u % in.nx, j = (u / in.nx) % in.ny, k = u / (in.nx * in.ny);
      for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            if ((!dx && !dy && !dz) || !allowed(env, in, i, j, k, dx, dy, dz)) continue;
            Counts c2 = c;
            const int h = std::abs(dx) + std::abs(dy);
            if (h == 1) ++c2[0];
            if (h == 2) ++c2[1];
            if (dz > 0) ++c2[2];
            if (dz < 0) ++c2[3];
            const double t2 = time_of(in, c2);
            if (t2 > in.horizon) continue;
            const double nb = st.step(b, i, j, k, dx, dy, dz, t, t2);
            if (std::isnan(nb)) continue;
            const int v = ((k + dz) * in.ny + (j + dy)) * in.nx + (i + dx);
            auto [it, fresh] = next.try_emplace({v, c2}, nb);
            if (!fresh) it->second = std::max(it->second, nb);
          }
    }
    std::swap(cur, next);
  }
  return out;
}

/// Time-invariant version of the step (durations only matter for the gain).
double step_static(const Stepper& st, double b, int i, int j, int k, int dx, int dy, int dz) {
  const Instance& in = st.in;
  const double dh = in.r * std::sqrt(double(dx * dx + dy * dy));
  const double up = dz > 0 ? in.r : 0, down = dz < 0 ? in.r : 0;
  const double tau = dh / in.p.speed_mps + up / in.p.climb_rate_mps + down / in.p.descent_rate_mps;
  return st.step(b, i, j, k, dx, dy, dz, 0.0, tau);  // env is time-invariant in these tests
}

double value_iteration_static(const GridEnv& env, const Instance& in, int s, int g) {
  Stepper st{env, in};
  const int n = in.nx * in.ny * in.nz;
  std::vector<double> B(n, -INFINITY);
  B[s] = in.p.initial_battery_j();
  for (int iter = 0; iter < 100000; ++iter) {
    bool changed = false;
    for (int u = 0; u < n; ++u) {
      if (!std::isfinite(B[u])) continue;
      const int i = u % in.nx, j = (u / in.nx) % in.ny, k = u / (in.nx * in.ny);
      for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            if ((!dx && !dy && !dz) || !allowed(env, in, i, j, k, dx, dy, dz)) continue;
            const double nb = step_static(st, B[u], i, j, k, dx, dy, dz);
            const int v = ((k + dz) * in.ny + (j + dy)) * in.nx + (i + dx);
            if (!std::isnan(nb) && nb > B[v]) {
              B[v] = nb;
              changed = true;
            }
          }
    }
    if (!changed) break;
  }
  return B[g];
}

void exhaustive(const Stepper& st, int u, double t, double b, int g, Brute& out) {
  const Instance& in = st.in;
  if (u == g) {
    out.best_battery = std::max(out.best_battery, b);
    out.min_time = std::min(out.min_time, t);
  }
  const int i = u % in.nx, j = (u / in.nx) % in.ny, k = u / (in.nx * in.ny);
  for (int dz = -1; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        if ((!dx && !dy && !dz) || !allowed(st.env, in, i, j, k, dx, dy, dz)) continue;
        const double dh = in.r * std::sqrt(double(dx * dx + dy * dy));
        const double tau = dh / in.p.speed_mps + (dz > 0 ? in.r / in.p.climb_rate_mps : 0) +
                           (dz < 0 ? in.r / in.p.descent_rate_mps : 0);
        if (t + tau > in.horizon) continue;
        const double nb = st.step(b, i, j, k, dx, dy, dz, t, t + tau);
        if (std::isnan(nb)) continue;
        exhaustive(st, ((k + dz) * in.ny + (j + dy)) * in.nx + (i + dx), t + tau, nb, g, out);
      }
}

Instance random_instance(std::mt19937& rng, int nx, int ny, int nz) {
  Instance in;
  in.nx = nx;
  in.ny = ny;
  in.nz = nz;
  in.p.speed_mps = 1.0;
  in.p.climb_rate_mps = 0.8;
  in.p.descent_rate_mps = 1.25;
  in.p.z_min_m = in.z0;
  in.p.z_max_m = in.z0 + (nz - 1) * in.r;
  in.p.power_cruise_w = 3;
  in.p.power_climb_w = 4;
  in.p.power_descent_w = 2;
  in.p.panel.efficiency = 1;
  in.p.panel.area_m2 = 1;
  // A third of the instances harvest more than they consume in the sun on every move, a third
  // only on descents (2.5 W against 2 W descending and 3 W level: the energy bound stays
  // usable there), a third on none (negative edge costs in the first two).
  constexpr double kIrradiance[] = {1.7, 2.5, 3.6};
  in.p.panel.irradiance_w_m2 = kIrradiance[std::uniform_int_distribution<int>(0, 2)(rng)];
  in.p.battery_capacity_j = 20;
  in.p.battery_min_j = std::uniform_real_distribution<double>(2, 10)(rng);
  in.p.battery_initial_j = std::uniform_real_distribution<double>(in.p.battery_min_j + 3, 20)(rng);
  return in;
}

EnergySearchConfig config_of(const Instance& in, TimeModel tm) {
  EnergySearchConfig c;
  c.vehicle = in.p;
  c.time_model = tm;
  c.horizon_s = in.horizon;
  return c;
}

LatticeSpec spec_of(const Instance& in) {
  LatticeSpec s;
  s.resolution_m = in.r;
  s.z_min_m = in.z0;
  s.z_max_m = in.z0 + (in.nz - 1) * in.r;
  return s;
}

bool close(double a, double b) { return std::abs(a - b) <= 1e-9 * std::max(1.0, std::abs(b)); }

/// Re-evaluates a planner's walk with evaluate_path and checks it against the planner's claim.
void check_walk(const GridEnv& env, const Lattice& lat, const Instance& in, const LabelPath& lp) {
  std::vector<Eigen::Vector3d> v;
  for (auto n : lp.nodes) v.push_back(lat.position(n));
  const auto m = evaluate_path(env, in.p, v, {}, std::sqrt(3.0) * in.r * (1 + 1e-9), nullptr);
  ASSERT_TRUE(m.feasible);
  ASSERT_TRUE(close(m.battery_final_j, lp.battery_j.back()));
  ASSERT_TRUE(close(m.flight_time_s, lp.times_s.back()));
}

std::pair<int, int> random_ends(std::mt19937& rng, const GridEnv& env, const Instance& in) {
  std::uniform_int_distribution<int> pi(0, in.nx - 1), pj(0, in.ny - 1), pk(0, in.nz - 1);
  int s, g, tries = 0;
  do {
    const int i = pi(rng), j = pj(rng), k = pk(rng);
    s = env.index(i, j, k);
    const int i2 = pi(rng), j2 = pj(rng), k2 = pk(rng);
    g = env.index(i2, j2, k2);
    if (!env.is_occupied(i, j, k) && !env.is_occupied(i2, j2, k2) && s != g) break;
  } while (++tries < 1000);
  return {s, g};
}

}  // namespace

TEST(EnergyPlanners, StaticSunMatchesBruteForce) {
  std::mt19937 rng(2024);
  int found_energy = 0, found_time = 0, with_gain = 0, descents_gain = 0;
  for (int trial = 0; trial < 200; ++trial) {
    Instance in = random_instance(rng, 6, 6, 3);
    GridEnv env(in.nx, in.ny, in.nz, in.r, in.z0);
    env.randomise(rng, 0.2, 0.5);
    const Lattice lat(env, spec_of(in));
    const auto [s, g] = random_ends(rng, env, in);
    if (in.p.panel.irradiance_w_m2 > 3) ++with_gain;
    const double sun_w = in.p.panel.irradiance_w_m2;  // efficiency 1, area 1 m^2
    if (sun_w > in.p.power_descent_w && sun_w < in.p.power_cruise_w) ++descents_gain;

    const double want_e = value_iteration_static(env, in, s, g);
    const auto e = energy_optimal(lat, env, s, g, config_of(in, TimeModel::Static));
    ASSERT_EQ(e.outcome == SearchOutcome::Found, std::isfinite(want_e)) << "trial " << trial;
    if (std::isfinite(want_e)) {
      ++found_energy;
      ASSERT_TRUE(close(e.battery_j.back(), want_e))
          << trial << ": " << e.battery_j.back() << " vs " << want_e;
      check_walk(env, lat, in, e);
    }

    const Brute want_t = layered(env, in, s, g);
    const auto t = time_optimal(lat, env, s, g, config_of(in, TimeModel::Static));
    ASSERT_EQ(t.outcome == SearchOutcome::Found, std::isfinite(want_t.min_time)) << trial;
    if (std::isfinite(want_t.min_time)) {
      ++found_time;
      ASSERT_TRUE(close(t.times_s.back(), want_t.min_time)) << trial;
      check_walk(env, lat, in, t);
      // The report's heuristic is never faster than the exact optimum.
      const auto h = time_heuristic(lat, env, s, g, config_of(in, TimeModel::Static));
      if (h.outcome == SearchOutcome::Found) {
        ASSERT_GE(h.times_s.back(), want_t.min_time - 1e-9);
        check_walk(env, lat, in, h);
      }
    }
  }
  EXPECT_GT(found_energy, 60);
  EXPECT_GT(found_time, 60);
  EXPECT_GT(with_gain, 40);
  EXPECT_GT(descents_gain, 40);
}

TEST(EnergyPlanners, TimeDependentShadowsMatchBruteForce) {
  std::mt19937 rng(77);
  int found = 0;
  for (int trial = 0; trial < 200; ++trial) {
    Instance in = random_instance(rng, 6, 6, 3);
    in.horizon = 6.1;
    // Four shadow slots of 1.3 s: the sun state of a cell changes during the flight.
    GridEnv env(in.nx, in.ny, in.nz, in.r, in.z0, 4, 1.3);
    env.randomise(rng, 0.2, 0.5);
    const Lattice lat(env, spec_of(in));
    const auto [s, g] = random_ends(rng, env, in);
    const Brute want = layered(env, in, s, g);

    const auto e = energy_optimal(lat, env, s, g, config_of(in, TimeModel::Exact));
    ASSERT_EQ(e.outcome == SearchOutcome::Found, std::isfinite(want.best_battery)) << trial;
    const auto t = time_optimal(lat, env, s, g, config_of(in, TimeModel::Exact));
    ASSERT_EQ(t.outcome == SearchOutcome::Found, std::isfinite(want.min_time)) << trial;
    if (!std::isfinite(want.best_battery)) continue;
    ++found;
    ASSERT_TRUE(close(e.battery_j.back(), want.best_battery)) << trial;
    ASSERT_TRUE(close(t.times_s.back(), want.min_time)) << trial;
    check_walk(env, lat, in, e);
    check_walk(env, lat, in, t);
  }
  EXPECT_GT(found, 60);
}

TEST(EnergyPlanners, ExhaustiveWalksConfirmDominance) {
  // No dominance at all: every walk within the horizon on a 3 x 2 x 2 lattice.
  std::mt19937 rng(5);
  int found = 0;
  for (int trial = 0; trial < 30; ++trial) {
    Instance in = random_instance(rng, 3, 2, 2);
    in.horizon = 4.1;
    GridEnv env(in.nx, in.ny, in.nz, in.r, in.z0, 3, 1.1);
    env.randomise(rng, 0.1, 0.5);
    const Lattice lat(env, spec_of(in));
    const auto [s, g] = random_ends(rng, env, in);
    Brute want;
    exhaustive(Stepper{env, in}, s, 0.0, in.p.initial_battery_j(), g, want);
    const Brute dp = layered(env, in, s, g);
    ASSERT_EQ(std::isfinite(want.best_battery), std::isfinite(dp.best_battery));
    const auto e = energy_optimal(lat, env, s, g, config_of(in, TimeModel::Exact));
    const auto t = time_optimal(lat, env, s, g, config_of(in, TimeModel::Exact));
    ASSERT_EQ(e.outcome == SearchOutcome::Found, std::isfinite(want.best_battery));
    if (!std::isfinite(want.best_battery)) continue;
    ++found;
    ASSERT_TRUE(close(dp.best_battery, want.best_battery));
    ASSERT_TRUE(close(e.battery_j.back(), want.best_battery));
    ASSERT_TRUE(close(t.times_s.back(), want.min_time));
  }
  EXPECT_GT(found, 10);
}

TEST(EnergyPlanners, HeuristicIsNotExact) {
  // A corridor where the fastest route runs through shadow: the heuristic (one label per
  // node) commits to the fast but draining prefix and then fails the battery check, while the
  // exact search keeps the slower sunlit label too.
  std::mt19937 rng(99);
  int worse = 0;
  for (int trial = 0; trial < 300; ++trial) {
    Instance in = random_instance(rng, 6, 6, 2);
    in.horizon = 1000.0;  // effectively unbounded: the heuristic has no horizon
    GridEnv env(in.nx, in.ny, in.nz, in.r, in.z0);
    env.randomise(rng, 0.2, 0.5);
    const Lattice lat(env, spec_of(in));
    const auto [s, g] = random_ends(rng, env, in);
    const auto t = time_optimal(lat, env, s, g, config_of(in, TimeModel::Static));
    const auto h = time_heuristic(lat, env, s, g, config_of(in, TimeModel::Static));
    if (t.outcome != SearchOutcome::Found) {
      ASSERT_NE(h.outcome, SearchOutcome::Found);  // exact finds everything feasible
      continue;
    }
    if (h.outcome != SearchOutcome::Found || h.times_s.back() > t.times_s.back() + 1e-9) ++worse;
  }
  EXPECT_GT(worse, 0);
}

TEST(EnergyPlanners, DerivedHorizon) {
  VehicleParams p;  // report: p_min = min(30, 34, 26) - 22.8 = 3.2 W; (670 - 50) / 3.2 s.
  EXPECT_NEAR(derived_horizon_s(p), 620.0 / 3.2, 1e-9);
  p.panel.irradiance_w_m2 = 1000;  // harvest beats descent power: no bound
  EXPECT_TRUE(std::isinf(derived_horizon_s(p)));
}
