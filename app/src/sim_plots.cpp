#include "helio/app/sim_plots.hpp"

#include "helio/mapping/units.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace helio::app {

using avoidance::ControllerParams;
using avoidance::SimResult;
using avoidance::SimStep;

namespace {

constexpr double kStripHeightPx = 150;
constexpr double kNearestCapM = 60;  ///< The distance panels stop here: far is far.
constexpr int kDiscSegments = 32;

const plot::Colour kObstacle{0.8, 0.475, 0.655};
const plot::Colour kPerceived{0.3, 0.3, 0.3};
const plot::Colour kCollision{0.85, 0.0, 0.0};
const plot::Colour kSwitchOn{0.35, 0.1, 0.55};
const plot::Colour kSwitchOff{0.337, 0.706, 0.914};

std::vector<Eigen::Vector2d> disc(const Eigen::Vector2d& c, double r) {
  std::vector<Eigen::Vector2d> ring;
  for (int i = 0; i < kDiscSegments; ++i) {
    const double a = 2 * std::numbers::pi * i / kDiscSegments;
    ring.push_back(c + r * Eigen::Vector2d(std::cos(a), std::sin(a)));
  }
  return ring;
}

std::vector<Eigen::Vector2d> flown(const SimResult& r) {
  std::vector<Eigen::Vector2d> out;
  for (const auto& s : r.steps) out.emplace_back(s.x, s.y);
  return out;
}

void draw_obstacles(plot::Panel& p, const SimResult& r, bool perceived) {
  std::vector<std::vector<Eigen::Vector2d>> start_discs, end_discs;
  for (const auto& o : r.obstacles) {
    if (o.truth.empty()) continue;
    p.polyline(o.truth, {kObstacle, 1.4, true}, "unknown obstacles (true track)");
    start_discs.push_back(disc(o.truth.front(), o.radius_m));
    end_discs.push_back(disc(o.truth.back(), o.radius_m));
  }
  if (!start_discs.empty()) {
    p.polygons(std::move(start_discs), kObstacle, 0.2, plot::Stroke{kObstacle, 1},
               "obstacle at start");
    p.polygons(std::move(end_discs), kObstacle, 0.55, plot::Stroke{kObstacle, 1},
               "obstacle at end");
  }
  if (perceived)
    for (const auto& tr : r.tracks) p.polyline(tr, {kPerceived, 1}, "perceived tracks");
}

void draw_events(plot::Panel& p, const SimEvents& e) {
  if (!e.avoidance_on.empty())
    p.markers(e.avoidance_on, plot::Marker::Triangle, kSwitchOn, 9, "avoidance on");
  if (!e.avoidance_off.empty())
    p.markers(e.avoidance_off, plot::Marker::Square, kSwitchOff, 7, "avoidance off");
  if (!e.collisions.empty())
    p.markers(e.collisions, plot::Marker::Cross, kCollision, 13, "collision");
}

std::vector<Eigen::Vector2d> series(const SimResult& r, double (*f)(const SimStep&)) {
  std::vector<Eigen::Vector2d> out;
  for (const auto& s : r.steps) out.emplace_back(s.t, f(s));
  return out;
}

double nearest_capped(const SimStep& s) { return std::min(s.nearest_m, kNearestCapM); }

void nearest_levels(plot::Panel& p, const ControllerParams& c) {
  p.hline(c.trigger_distance_m, {plot::kGrey, 1, true}, "D");
  p.hline(c.safety_distance_m, {plot::kGrey, 1, true}, "safety");
  p.hline(0, {kCollision, 1, true}, "contact");
}

std::string run_title(const SimResult& r) {
  return std::string(to_string(r.mode)) + ": " + to_string(r.outcome) + ", " +
         std::to_string(r.collisions) + " collision(s)";
}

}  // namespace

SimEvents sim_events(const SimResult& r) {
  SimEvents e;
  for (std::size_t i = 0; i < r.steps.size(); ++i) {
    const SimStep& s = r.steps[i];
    const bool inside = s.nearest_m < 0;
    const bool was_inside = i > 0 && r.steps[i - 1].nearest_m < 0;
    if (inside && !was_inside) e.collisions.emplace_back(s.x, s.y);
    if (i > 0 && s.mode != r.steps[i - 1].mode)
      (s.mode ? e.avoidance_on : e.avoidance_off).emplace_back(s.x, s.y);
  }
  return e;
}

plot::Figure sim_top_view_plot(const planning::ScenarioWorld& world, const SimResult& r) {
  plot::Figure fig("Closed loop, top view - " + run_title(r), plot::kMapFigureWidthPx);
  auto& p = plot::world_map_panel(fig, world);
  draw_obstacles(p, r, true);
  // The plan is drawn over the flight, thinner and dashed, so both stay visible.
  p.polyline(flown(r), {plot::palette(0), 2.4}, "flown trajectory");
  if (!r.plan.empty()) p.polyline(r.plan, {plot::palette(1), 1.4, true}, "planned path");
  if (!r.steps.empty())
    p.markers({{r.steps.front().x, r.steps.front().y}}, plot::Marker::Circle, plot::kBlack,
              plot::kMarkerPx, "start");
  draw_events(p, sim_events(r));
  return fig;
}

plot::Figure sim_timeline_plot(const SimResult& r, const ControllerParams& c) {
  plot::Figure fig("Simulation data - " + run_title(r));
  // The three panels share one time axis.
  const double t1 = r.steps.empty() ? 1.0 : std::max(1e-6, r.steps.back().t);
  double umax = 1, dmin = 0, dmax = c.trigger_distance_m;
  for (const auto& s : r.steps) {
    umax = std::max(umax, rad_to_deg(std::abs(s.turn_rate)));
    dmin = std::min(dmin, s.nearest_m);
    dmax = std::max(dmax, nearest_capped(s));
  }
  auto& u = fig.add_panel("time (s)", "turn rate u (deg/s)", kStripHeightPx);
  u.set_range({0, t1, -1.1 * umax, 1.1 * umax});
  u.polyline(series(r, [](const SimStep& s) { return rad_to_deg(s.turn_rate); }),
             {plot::palette(1), 1.2}, "turn rate u");
  auto& m = fig.add_panel("time (s)", "status (0 / 1)", kStripHeightPx);
  m.set_range({0, t1, -0.1, 1.15});
  m.polyline(series(r, [](const SimStep& s) { return double(s.sensor); }), {plot::palette(1), 1.2},
             "sensor sees an obstacle");
  m.polyline(series(r, [](const SimStep& s) { return 0.9 * s.mode; }), {plot::palette(0), 1.2},
             "avoiding (0.9 = on)");
  auto& d = fig.add_panel("time (s)", "nearest surface (m)", kStripHeightPx);
  d.set_range({0, t1, dmin - 1, 1.1 * dmax});
  nearest_levels(d, c);
  d.polyline(series(r, nearest_capped), {plot::palette(2), 1.4},
             "nearest surface (capped at 60 m)");
  return fig;
}

plot::Figure sim_compare_plot(const planning::ScenarioWorld& world,
                              const std::vector<SimResult>& results, const ControllerParams& c) {
  plot::Figure fig("Modes compared: plans (dashed) and flights (solid)", plot::kMapFigureWidthPx);
  auto& p = plot::world_map_panel(fig, world);
  if (!results.empty()) draw_obstacles(p, results.front(), false);
  SimEvents all;
  for (std::size_t i = 0; i < results.size(); ++i) {
    const auto& r = results[i];
    const std::string mode = to_string(r.mode);
    p.polyline(flown(r), {plot::palette(i), 2.2},
               mode + " flown (" + std::to_string(r.collisions) + " collisions)");
    const SimEvents e = sim_events(r);
    for (auto [to, from] : {std::pair{&all.collisions, &e.collisions},
                            {&all.avoidance_on, &e.avoidance_on},
                            {&all.avoidance_off, &e.avoidance_off}})
      to->insert(to->end(), from->begin(), from->end());
  }
  // Plans over the flights, thinner and dashed, so both stay visible.
  for (std::size_t i = 0; i < results.size(); ++i)
    if (!results[i].plan.empty())
      p.polyline(results[i].plan, {plot::palette(i), 1.3, true},
                 std::string(to_string(results[i].mode)) + " plan");
  if (!results.empty() && !results.front().steps.empty())
    p.markers({{results.front().steps.front().x, results.front().steps.front().y}},
              plot::Marker::Circle, plot::kBlack, plot::kMarkerPx, "start");
  draw_events(p, all);
  auto& d = fig.add_panel("time (s)", "nearest surface (m)", 200);
  nearest_levels(d, c);
  for (std::size_t i = 0; i < results.size(); ++i)
    d.polyline(series(results[i], nearest_capped), {plot::palette(i), 1.4},
               to_string(results[i].mode));
  return fig;
}

}  // namespace helio::app
