// Test environment aligned with a planning lattice: cells of size r, node (i, j, k) at
// ((i + 1/2) r, (j + 1/2) r, z0 + k r). Occupancy per cell; sunlit per cell and time slot
// (slot = floor(t / slot_s), clamped), so shadows can change during a flight.
#pragma once

#include "helio/planning/lattice.hpp"
#include "helio/shadow/environment.hpp"

#include <cmath>
#include <random>
#include <vector>

namespace helio::planning::test {

/// The lattice over a GridEnv(nx, ny, nz, r, z0): spacing r, nz levels from z0.
inline LatticeSpec spec_for(double r, double z0, int nz) {
  LatticeSpec s;
  s.resolution_m = r;
  s.z_min_m = z0;
  s.z_max_m = z0 + (nz - 1) * r;
  return s;
}

class GridEnv final : public shadow::Environment {
 public:
  GridEnv(int nx, int ny, int nz, double r, double z0, int slots = 1, double slot_s = 1e9)
      : nx_(nx),
        ny_(ny),
        nz_(nz),
        r_(r),
        z0_(z0),
        slots_(slots),
        slot_s_(slot_s),
        occ_(std::size_t(nx) * ny * nz, 0),
        lit_(std::size_t(nx) * ny * nz * slots, 1) {}

  int cell(const Eigen::Vector3d& p) const {
    const int i = int(std::floor(p.x() / r_)), j = int(std::floor(p.y() / r_));
    const int k = int(std::lround((p.z() - z0_) / r_));
    if (i < 0 || j < 0 || k < 0 || i >= nx_ || j >= ny_ || k >= nz_) return -1;
    return (k * ny_ + j) * nx_ + i;
  }
  int index(int i, int j, int k) const { return (k * ny_ + j) * nx_ + i; }
  void set_occupied(int i, int j, int k, bool v) { occ_[index(i, j, k)] = v; }
  void set_lit(int i, int j, int k, int slot, bool v) {
    lit_[std::size_t(index(i, j, k)) * slots_ + slot] = v;
  }
  bool is_occupied(int i, int j, int k) const { return occ_[index(i, j, k)] != 0; }
  int slot_of(double t) const {
    int s = int(std::floor(t / slot_s_));
    return s < 0 ? 0 : (s >= slots_ ? slots_ - 1 : s);
  }

  /// Random obstacles with probability p_occ and random sun with probability p_lit.
  void randomise(std::mt19937& rng, double p_occ, double p_lit) {
    std::bernoulli_distribution occ(p_occ), lit(p_lit);
    for (auto& o : occ_) o = occ(rng);
    for (auto& l : lit_) l = lit(rng);
  }

  Eigen::AlignedBox3d bounds() const override {
    return {Eigen::Vector3d(0, 0, z0_ - r_ / 2),
            Eigen::Vector3d(nx_ * r_, ny_ * r_, z0_ + (nz_ - 1) * r_ + r_ / 2)};
  }
  shadow::Occupancy occupancy(const Eigen::Vector3d& p) const override {
    const int c = cell(p);
    if (c < 0) return shadow::Occupancy::unknown;
    return occ_[c] != 0 ? shadow::Occupancy::occupied : shadow::Occupancy::free;
  }
  double clearance(const Eigen::Vector3d& p) const override { return occupied(p) ? 0 : 1e9; }
  bool sunlit(const Eigen::Vector3d& p, shadow::UtcTime t) const override {
    const int c = cell(p);
    if (c < 0) return false;
    return lit_[std::size_t(c) * slots_ + slot_of(t.unix_s)] != 0;
  }
  double solar_power(const shadow::Pose& pose, shadow::UtcTime t) const override {
    return sunlit(pose.position, t) ? 10.0 : 0.0;
  }
  shadow::SunPosition sun(shadow::UtcTime) const override { return {}; }

 private:
  int nx_, ny_, nz_;
  double r_, z0_;
  int slots_;
  double slot_s_;
  std::vector<char> occ_, lit_;
};

}  // namespace helio::planning::test
