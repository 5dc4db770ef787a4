// replay_json (helio/app/sim_output.hpp): the thinning of the sensor returns. A run of the
// report's dynamic scene replayed as a map-less (reactive) vehicle with a dense sensor keeps
// every wall return: counted here, the replay holds at most
// kReplayMaxDetections, spread over the frames, and none between frames.
#include "helio/app/sim_output.hpp"
#include "helio/app/world.hpp"
#include "helio/avoidance/simulator.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>

namespace {

using namespace helio;

TEST(Replay, DetectionsAreThinnedToTheCapAndOnlyOnFrameSteps) {
  avoidance::DynamicScenario sc = avoidance::load_dynamic_scenario(
      std::filesystem::path(HELIO_ASSETS_DIR) / "scenarios" / "report_dynamic_urban.json");
  const auto world = app::load_world(sc.mission);
  avoidance::SimResult r = avoidance::simulate(sc, world, avoidance::SimMode::Hybrid);
  ASSERT_TRUE(r.reached_goal);
  // Replayed as reactive (no known-map removal) with 10 000 rays a frame.
  r.mode = avoidance::SimMode::Reactive;
  sc.sensor.h_rays = 200;
  sc.sensor.v_rays = 50;
  const nlohmann::json replay = app::replay_json(sc, world, r, "dense");
  const long every = std::lround(1.0 / (sc.sensor.rate_hz * sc.sim.dt_s));
  std::size_t total = 0, frames_with_returns = 0;
  for (std::size_t k = 0; k < replay["steps"].size(); ++k) {
    const std::size_t n = replay["steps"][k]["detections"].size();
    if (k % std::size_t(every) != 0) {
      EXPECT_EQ(n, 0u) << "step " << k << " is between frames";
    }
    total += n;
    frames_with_returns += n > 0;
  }
  EXPECT_LE(total, app::kReplayMaxDetections);
  EXPECT_GT(total, app::kReplayMaxDetections / 10) << "thinned far below the cap";
  EXPECT_GT(frames_with_returns, replay["steps"].size() / std::size_t(every) / 2);
}

}  // namespace
