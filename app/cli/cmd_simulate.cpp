// helio simulate SCENARIO [--mode hybrid|reactive|global] [--compare] [--seed N] --out DIR
// helio simulate --monte-carlo N [--seed S] [--mode M]... --out DIR
// Flies a dynamic scenario (docs/avoidance.md) in closed loop, or many seeded random ones.
#include "command_registry.hpp"

#include "helio/app/plan_output.hpp"
#include "helio/app/sim_output.hpp"
#include "helio/app/world.hpp"
#include "helio/avoidance/simulator.hpp"
#include "helio/mapping/errors.hpp"

#include <nlohmann/json.hpp>

#include <cstdio>
#include <iostream>
#include <memory>

namespace helio::cli {
namespace {

using namespace helio::app;
using namespace helio::avoidance;

struct Args {
  std::string scenario, out;
  std::vector<std::string> modes;
  bool compare = false;
  long long seed = -1;
  int monte_carlo = 0;
};

void print_summary(const SimResult& r) {
  std::cout << to_string(r.mode) << ": " << to_string(r.outcome) << " (" << r.reason
            << "); collisions " << r.collisions << ", min clearance " << r.min_clearance_m
            << " m, time " << r.time_s << " s, energy used " << r.energy_used_j << " J, solar "
            << r.solar_gained_j << " J, battery " << r.battery_final_j << " J; simulated "
            << (r.wall_time_s > 0 ? r.time_s / r.wall_time_s : 0) << "x real time\n";
}

int run_scenario(const Args& a) {
  if (a.out.empty()) throw RangeError("helio simulate: --out DIR is required");
  DynamicScenario sc = load_dynamic_scenario(a.scenario);
  if (a.seed >= 0) sc.sim.seed = std::uint64_t(a.seed);
  const auto world = app::load_world(sc.mission);
  check_scenario(sc, world);
  const std::string name = sc.mission.name.empty() ? a.scenario : sc.mission.name;
  std::cout << "scenario " << name << ": " << world.note << "; " << sc.obstacles.size()
            << " unknown obstacles\n";
  if (a.compare) {
    std::vector<SimResult> results;
    for (SimMode m : {SimMode::Hybrid, SimMode::Reactive, SimMode::Global}) {
      results.push_back(simulate(sc, world, m));
      print_summary(results.back());
      write_sim_files(std::filesystem::path(a.out) / to_string(m), sc, world, results.back(), name);
    }
    std::cout << compare_table(results);
    write_compare(a.out, world, results, name, sc.controller);
    std::cout << "wrote " << a.out << "\n";
    return 0;  // Every mode ran; their outcomes are in the table.
  }
  const SimMode mode =
      a.modes.empty() ? SimMode::Hybrid : parse_sim_mode(a.modes.front(), "--mode");
  const SimResult r = simulate(sc, world, mode);
  print_summary(r);
  write_sim_files(a.out, sc, world, r, name);
  std::cout << "wrote " << a.out << "\n";
  return r.reached_goal && r.collisions == 0 ? 0 : 1;
}

int run_monte_carlo(const Args& a) {
  if (a.out.empty()) throw RangeError("helio simulate: --out DIR is required");
  std::vector<SimMode> modes;
  for (const auto& m : a.modes) modes.push_back(parse_sim_mode(m, "--mode"));
  if (modes.empty()) modes = {SimMode::Hybrid, SimMode::Reactive, SimMode::Global};
  const std::uint64_t seed = a.seed >= 0 ? std::uint64_t(a.seed) : 1;
  const auto stats = monte_carlo(a.monte_carlo, seed, modes);
  nlohmann::json list = nlohmann::json::array();
  char b[200];
  std::snprintf(b, sizeof b, "%-9s %5s %10s %9s %8s %14s %11s\n", "mode", "runs", "collided",
                "reached", "no_plan", "mean_energy_J", "mean_time_s");
  std::cout << b;
  std::string table = b;
  for (const auto& s : stats) {
    std::snprintf(b, sizeof b, "%-9s %5d %9.1f%% %8.1f%% %8d %14.1f %11.1f\n", to_string(s.mode),
                  s.runs, 100.0 * s.collided / s.runs, 100.0 * s.reached / s.runs, s.no_plan,
                  s.mean_energy_j, s.mean_time_s);
    std::cout << b;
    table += b;
    // Which runs failed, so that a failure can be replayed (random_scenario(seed)).
    auto seeds_line = [&](const char* what, const std::vector<std::uint64_t>& v) {
      if (v.empty()) return;
      std::string line = std::string("  ") + what + " seeds:";
      for (auto sd : v) line += " " + std::to_string(sd);
      std::cout << line << "\n";
      table += line + "\n";
    };
    seeds_line("collided", s.collided_seeds);
    seeds_line("missed goal", s.missed_seeds);
    list.push_back({{"mode", to_string(s.mode)},
                    {"runs", s.runs},
                    {"collided", s.collided},
                    {"reached_goal", s.reached},
                    {"no_plan", s.no_plan},
                    {"collision_rate", double(s.collided) / s.runs},
                    {"goal_rate", double(s.reached) / s.runs},
                    {"mean_net_energy_j", s.mean_energy_j},
                    {"mean_time_s", s.mean_time_s},
                    {"collided_seeds", s.collided_seeds},
                    {"missed_goal_seeds", s.missed_seeds},
                    {"seed", seed}});
  }
  write_text_file(std::filesystem::path(a.out) / "monte_carlo.json", list.dump(2) + "\n");
  write_text_file(std::filesystem::path(a.out) / "monte_carlo.txt", table);
  std::cout << "wrote " << a.out << "\n";
  return 0;
}

const RegisterCommand kSimulate([](CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "simulate", "Fly a dynamic scenario in closed loop (sensor, perception, avoidance)");
  auto a = std::make_shared<Args>();
  cmd->add_option("scenario", a->scenario, "Dynamic scenario JSON file (docs/avoidance.md)");
  cmd->add_option("--mode", a->modes,
                  "hybrid (plan + pure pursuit + reactive law, default), reactive (no map) or "
                  "global (plan tracked blindly); with --monte-carlo, may be repeated")
      ->check(CLI::IsMember({"hybrid", "reactive", "global"}));
  cmd->add_flag("--compare", a->compare,
                "Run all three modes; write DIR/<mode>/..., compare.json, compare.txt, "
                "compare.svg");
  cmd->add_option("--seed", a->seed,
                  "Seed of the sensor noise (scenario form) or of the first random scenario "
                  "(--monte-carlo; default 1)");
  cmd->add_option("--monte-carlo", a->monte_carlo,
                  "Run N seeded random scenarios per mode instead of a scenario file")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--out", a->out, "Output directory (created)")->required();
  return [a]() {
    if (a->monte_carlo > 0) {
      if (!a->scenario.empty())
        throw RangeError("helio simulate: give a SCENARIO or --monte-carlo N, not both");
      return run_monte_carlo(*a);
    }
    if (a->scenario.empty())
      throw RangeError("helio simulate: give a SCENARIO file or --monte-carlo N");
    if (a->compare && !a->modes.empty())
      throw RangeError("helio simulate: --compare runs every mode; drop --mode");
    return run_scenario(*a);
  };
});

}  // namespace
}  // namespace helio::cli
