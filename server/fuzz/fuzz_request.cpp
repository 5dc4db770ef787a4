// libFuzzer target for the request parser: every input line goes through Dispatcher::handle
// on one session, as the server does. Properties checked on every reply: it is one line of
// JSON, an object with "jsonrpc":"2.0", an "id", and exactly one of "result" and "error"
// (with an integer code and a string message); where the fast path (fast_path.hpp) answers,
// its reply equals the general path's byte for byte. Anything else, or a crash, is a finding.
//
// Build and run: scripts/fuzz.sh (clang-14, -DHELIO_BUILD_FUZZ=ON); replayed over its corpus
// by the ctest `fuzz_request_corpus` (tests/fuzz/replay_main.cpp).
#include "helio/mapping/bundle.hpp"
#include "helio/server/fast_path.hpp"
#include "helio/server/protocol.hpp"
#include "helio/shadow/sun.hpp"
#include "server/city_fixture.hpp"  // the box city of the server tests (tests/)

#include <nlohmann/json.hpp>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string_view>

namespace {

using helio::shadow::UtcTime;

/// Closed-form world: ground at z = 0, one box building [10, 20]^2 x [0, 30] m.
class FuzzEnv final : public helio::shadow::Environment {
 public:
  Eigen::AlignedBox3d bounds() const override {
    return {Eigen::Vector3d(-50, -50, 0), Eigen::Vector3d(50, 50, 60)};
  }
  helio::shadow::Occupancy occupancy(const Eigen::Vector3d& p) const override {
    using helio::shadow::Occupancy;
    if (!bounds().contains(p)) return Occupancy::unknown;
    const bool in_box = p.x() >= 10 && p.x() <= 20 && p.y() >= 10 && p.y() <= 20 && p.z() <= 30;
    return in_box ? Occupancy::occupied : Occupancy::free;
  }
  double clearance(const Eigen::Vector3d& p) const override { return occupied(p) ? 0 : 1; }
  bool sunlit(const Eigen::Vector3d& p, UtcTime) const override { return p.z() > 30; }
  double solar_power(const helio::shadow::Pose& pose, UtcTime t) const override {
    return sunlit(pose.position, t) ? 20.0 : 0.0;
  }
  helio::shadow::SunPosition sun(UtcTime t) const override {
    return helio::shadow::sun_position(52.0, 13.4, 40.0, t);
  }
};

[[noreturn]] void finding(const char* what, std::string_view reply) {
  std::fprintf(stderr, "fuzz_request: %s: %.*s\n", what, static_cast<int>(reply.size()),
               reply.data());
  std::abort();
}

void check_reply(const std::string& reply) {
  if (reply.find('\n') != std::string::npos) finding("reply contains a newline", reply);
  const auto j = nlohmann::json::parse(reply, nullptr, /*allow_exceptions=*/false);
  if (!j.is_object()) finding("reply is not a JSON object", reply);
  if (!j.contains("jsonrpc") || j["jsonrpc"] != "2.0") finding("reply without jsonrpc 2.0", reply);
  if (!j.contains("id")) finding("reply without id", reply);
  const bool result = j.contains("result"), error = j.contains("error");
  if (result == error) finding("reply needs exactly one of result and error", reply);
  if (error && !(j["error"].is_object() && j["error"].contains("code") &&
                 j["error"]["code"].is_number_integer() && j["error"].contains("message") &&
                 j["error"]["message"].is_string()))
    finding("malformed error object", reply);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const FuzzEnv env;
  static const helio::server::Dispatcher dispatcher = [] {
    helio::server::Limits limits;
    limits.max_request_bytes = 1 << 16;
    limits.max_batch_points = 1000;
    limits.max_plan_time_s = 0.05;  // plan requests must not make the fuzzer time out
    limits.max_plan_nodes = 20000;
    return helio::server::Dispatcher(env, helio::server::BundleInfo{}, limits, {},
                                     helio::server::CityServices{helio::server::test::box_city()});
  }();
  helio::server::Dispatcher::Session session;
  std::string_view rest(reinterpret_cast<const char*>(data), size);
  // Lines as the server splits them; the last one need not end with a newline.
  while (!rest.empty()) {
    const std::size_t nl = rest.find('\n');
    std::string_view line = rest.substr(0, nl);
    rest = nl == std::string_view::npos ? std::string_view() : rest.substr(nl + 1);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    // Differential check: the fast path, when it answers, answers exactly as the general one.
    const auto fast =
        helio::server::detail::fast_reply(line, env, dispatcher.limits().max_batch_points);
    const auto outcome = dispatcher.handle_general(line, session);
    check_reply(outcome.reply);
    if (fast && *fast != outcome.reply) {
      std::fprintf(stderr, "fast:    %s\n", fast->c_str());
      finding("the fast path differs from the general path", outcome.reply);
    }
    if (outcome.close) break;
  }
  return 0;
}
