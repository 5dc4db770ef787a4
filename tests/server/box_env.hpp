// A small analytic Environment for the server tests: flat ground at z = 0 and one box
// building [10, 20] x [10, 20] x [0, 30] m inside the mapped volume [-50, 50]^2 x [0, 60] m.
// Everything is closed-form, so answers can be checked by hand; the sun is ERFA's
// (shadow::sun_position) at 52 N, 13.4 E, 40 m. An optional gate makes sunlit() block until
// released (to hold a request in flight while the server is told to stop).
#pragma once

#include "helio/shadow/environment.hpp"
#include "helio/shadow/solar.hpp"
#include "helio/shadow/sun.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <limits>
#include <mutex>

namespace helio::server::test {

/// A gate that environment calls can be held at: while it is closed, hold() blocks (at most
/// 20 s) until it opens; the test counts the calls held now and those ever held.
class Gate {
 public:
  void close() {
    std::lock_guard l(m_);
    closed_ = true;
  }
  void open() {
    {
      std::lock_guard l(m_);
      closed_ = false;
    }
    cv_.notify_all();
  }
  void hold() {
    std::unique_lock l(m_);
    if (!closed_) return;
    ++inside_;
    ++entered_;
    cv_.notify_all();
    cv_.wait_for(l, std::chrono::seconds(20), [&] { return !closed_; });
    --inside_;
    cv_.notify_all();
  }
  /// Waits (at most `limit`) until exactly n calls are held.
  bool wait_inside(int n, std::chrono::milliseconds limit = std::chrono::seconds(10)) const {
    std::unique_lock l(m_);
    return cv_.wait_for(l, limit, [&] { return inside_ == n; });
  }
  /// Waits (at most `limit`) until a call has been held.
  bool wait_entered(std::chrono::milliseconds limit) const {
    std::unique_lock l(m_);
    return cv_.wait_for(l, limit, [&] { return entered_ > 0; });
  }
  int inside() const {
    std::lock_guard l(m_);
    return inside_;
  }

 private:
  mutable std::mutex m_;
  mutable std::condition_variable cv_;
  bool closed_ = false;
  int inside_ = 0;
  int entered_ = 0;
};

class BoxEnv final : public shadow::Environment {
 public:
  static constexpr double kClearanceCap = 50.0;
  const Eigen::Vector3d lo{10, 10, 0}, hi{20, 20, 30};

  Eigen::AlignedBox3d bounds() const override {
    return {Eigen::Vector3d(-50, -50, 0), Eigen::Vector3d(50, 50, 60)};
  }
  shadow::Occupancy occupancy(const Eigen::Vector3d& p) const override {
    if (!bounds().contains(p)) return shadow::Occupancy::unknown;
    const bool in_box = (p.array() >= lo.array()).all() && (p.array() <= hi.array()).all();
    return in_box ? shadow::Occupancy::occupied : shadow::Occupancy::free;
  }
  double clearance(const Eigen::Vector3d& p) const override {
    if (occupied(p)) return 0;
    const Eigen::Vector3d d = (lo - p).cwiseMax(p - hi).cwiseMax(Eigen::Vector3d::Zero());
    return std::min({d.norm(), p.z(), kClearanceCap});
  }
  shadow::SunPosition sun(shadow::UtcTime t) const override {
    return shadow::sun_position(52.0, 13.4, 40.0, t);
  }
  bool sunlit(const Eigen::Vector3d& p, shadow::UtcTime t) const override {
    wait_gate();
    return lit(p, sun(t).direction_enu);
  }
  double solar_power(const shadow::Pose& pose, shadow::UtcTime t) const override {
    const shadow::SunPosition s = sun(t);
    return shadow::solar_power(shadow::SolarParams{}, pose, s, lit(pose.position, s.direction_enu),
                               pose.position.z());
  }

  /// Slab test: does the ray p + u s, u > 0, meet the box? Sun below the horizon: not lit.
  bool lit(const Eigen::Vector3d& p, const Eigen::Vector3d& s) const {
    if (s.z() <= 0) return false;
    double u0 = 0, u1 = std::numeric_limits<double>::infinity();
    for (int i = 0; i < 3; ++i) {
      if (s[i] == 0) {
        if (p[i] < lo[i] || p[i] > hi[i]) return true;
        continue;
      }
      double a = (lo[i] - p[i]) / s[i], b = (hi[i] - p[i]) / s[i];
      if (a > b) std::swap(a, b);
      u0 = std::max(u0, a);
      u1 = std::min(u1, b);
      if (u0 > u1) return true;
    }
    return false;
  }

  // --- gate (sunlit() blocks while it is closed) ---
  void close_gate() { gate_.close(); }
  void open_gate() { gate_.open(); }
  /// Waits (bounded) until a call has been blocked at the gate.
  bool wait_entered(std::chrono::milliseconds limit) const { return gate_.wait_entered(limit); }

 private:
  void wait_gate() const { gate_.hold(); }
  mutable Gate gate_;
};

/// A BoxEnv behind a wrapper: every query forwards to the box, so a test environment that
/// records or counts one query overrides only that one.
class ForwardingBoxEnv : public shadow::Environment {
 public:
  Eigen::AlignedBox3d bounds() const override { return box_.bounds(); }
  shadow::Occupancy occupancy(const Eigen::Vector3d& p) const override { return box_.occupancy(p); }
  double clearance(const Eigen::Vector3d& p) const override { return box_.clearance(p); }
  bool sunlit(const Eigen::Vector3d& p, shadow::UtcTime t) const override {
    return box_.sunlit(p, t);
  }
  double solar_power(const shadow::Pose& pose, shadow::UtcTime t) const override {
    return box_.solar_power(pose, t);
  }
  shadow::SunPosition sun(shadow::UtcTime t) const override { return box_.sun(t); }
  const BoxEnv& box() const { return box_; }

 protected:
  BoxEnv box_;
};

}  // namespace helio::server::test
