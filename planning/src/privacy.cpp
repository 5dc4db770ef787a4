#include "helio/planning/privacy.hpp"

#include "helio/mapping/errors.hpp"
#include "helio/planning/energy.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <string>

namespace helio::planning {

void PrivacyModel::validate(const std::string& where) const {
  if (!(c1_m > 0) || !(c2_m > c1_m) || !std::isfinite(c2_m))
    throw RangeError(where + ": need 0 < c1 < c2, got c1 = " + std::to_string(c1_m) +
                     ", c2 = " + std::to_string(c2_m));
  for (std::size_t j = 0; j < centers.size(); ++j)
    if (!centers[j].allFinite())
      throw RangeError(where + ": centre " + std::to_string(j) + " is not finite");
}

double PrivacyModel::intensity(std::size_t j, const Eigen::Vector3d& p) const {
  const double e = (p - centers[j]).norm();
  if (e >= c2_m) return 0.0;
  if (e <= c1_m) return 1.0;
  return (c2_m - e) / (c2_m - c1_m);
}

double PrivacyModel::rate(const Eigen::Vector3d& p) const {
  double s = 0;
  for (std::size_t j = 0; j < centers.size(); ++j) s += intensity(j, p);
  return s;
}

bool PrivacyModel::no_fly(const Eigen::Vector3d& p) const {
  for (const auto& c : centers)
    if ((p - c).norm() <= c1_m) return true;
  return false;
}

PrivacyPath privacy_dp(const Lattice& lat, const PrivacyModel& model, const VehicleParams& vp,
                       std::uint32_t s, std::uint32_t g, std::size_t max_steps) {
  PrivacyPath out;
  if (s >= lat.size() || g >= lat.size() || !lat.free(s) || !lat.free(g)) return out;
  const std::size_t n = lat.size();
  constexpr double kInf = std::numeric_limits<double>::infinity();
  std::vector<double> rate(n, -1.0);
  auto rate_at = [&](std::uint32_t v) {
    if (rate[v] < 0) rate[v] = model.rate(lat.position(v));
    return rate[v];
  };
  std::array<double, 26> tau{};
  for (int m = 0; m < 26; ++m) {
    const auto& mv = lattice_moves()[m];
    const double r = lat.resolution();
    tau[m] = segment_cost(vp, r * std::sqrt(double(mv.dx * mv.dx + mv.dy * mv.dy)), mv.dz * r)
                 .duration_s;
  }
  // Forward form of the report's backward recursion: V_k(v) = least cost of reaching v from
  // the start in exactly k moves; the answer is min_k V_k(goal), k <= max_steps.
  std::vector<double> cur(n, kInf), next(n, kInf);
  std::vector<std::uint8_t> move_of;  // (k, v) -> move that reached v at stage k (255: none)
  move_of.assign((max_steps + 1) * n, 255);
  cur[s] = 0;
  double best = s == g ? 0.0 : kInf;
  std::size_t best_k = 0;
  std::vector<std::uint32_t> frontier{s}, nfront;
  std::vector<std::uint8_t> in_next(n, 0);
  for (std::size_t k = 1; k <= max_steps && !frontier.empty(); ++k) {
    nfront.clear();
    for (std::uint32_t u : frontier) {
      ++out.expanded;
      const double cu = cur[u];
      if (cu >= best) continue;  // costs are >= 0: cannot improve on the best found
      std::uint32_t mask = lat.move_mask(u);
      while (mask) {
        const int m = std::countr_zero(mask);
        mask &= mask - 1;
        const auto v = static_cast<std::uint32_t>(std::int64_t(u) + lat.offset(m));
        const double c = cu + 0.5 * tau[m] * (rate_at(u) + rate_at(v));
        if (c < next[v]) {
          next[v] = c;
          move_of[k * n + v] = static_cast<std::uint8_t>(m);
          if (!in_next[v]) {
            in_next[v] = 1;
            nfront.push_back(v);
          }
        }
      }
    }
    for (std::uint32_t v : frontier) cur[v] = kInf;
    std::swap(cur, next);
    std::swap(frontier, nfront);
    for (std::uint32_t v : frontier) in_next[v] = 0;
    if (cur[g] < best) {
      best = cur[g];
      best_k = k;
    }
  }
  if (!std::isfinite(best)) return out;
  out.found = true;
  out.cost = best;
  out.steps = best_k;
  std::uint32_t v = g;
  out.nodes.push_back(v);
  for (std::size_t k = best_k; k > 0; --k) {
    const int m = move_of[k * n + v];
    v = static_cast<std::uint32_t>(std::int64_t(v) - lat.offset(m));
    out.nodes.push_back(v);
  }
  std::reverse(out.nodes.begin(), out.nodes.end());
  return out;
}

}  // namespace helio::planning
