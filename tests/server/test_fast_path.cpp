// The Dispatcher's fast path (fast_path.hpp) must answer exactly as the general nlohmann
// path: for every request below, either it declines (nullopt) or its reply equals
// handle_general's byte for byte. The requests that must take it are checked to take it.
#include "box_env.hpp"

#include "helio/server/fast_path.hpp"
#include "helio/server/protocol.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <vector>

namespace helio::server {
namespace {

using test::BoxEnv;

struct Case {
  std::string line;
  bool must_be_fast;
};

TEST(FastPath, AgreesWithTheGeneralPathByteForByte) {
  BoxEnv env;
  Limits limits;
  limits.max_batch_points = 4;
  const Dispatcher d(env, std::nullopt, limits);
  const std::vector<Case> cases = {
      {R"({"id":1,"method":"sunlit","params":{"point":[0,0,5],"time":"2024-06-21T11:00:00Z"}})",
       true},
      {R"({"jsonrpc":"2.0","id":"abc","method":"sunlit","params":{"time":"2024-06-21T11:00:00Z","point":[15,25,1]}})",
       true},
      {R"( { "params" : { "point" : [ -1.5e1 , 0.25 , 5E0 ] , "time" : 1718967600 } , "method" : "sunlit" } )",
       true},
      {R"({"id":-7,"method":"sunlit","params":{"points":[[0,0,5],[15,25,1],[15,5,1]],"time":"2024-06-21T11:00:00Z"}})",
       true},
      {R"({"id":8,"method":"sunlit","params":{"points":[],"time":"2024-06-21T11:00:00Z"}})", true},
      {R"({"id":9,"method":"occupied","params":{"point":[15,15,10]}})", true},
      {R"({"id":10,"method":"occupied","params":{"points":[[15,15,10],[0,0,10],[0,0,-1],[99,0,1]]}})",
       true},
      {R"({"id":11,"method":"sunlit","params":{"point":[0,0,5],"time":"2024-06-21T23:00:00Z"}})",
       true},
      // Shapes the fast path leaves to the general path (errors and unusual forms).
      {R"({"id":1.5,"method":"sunlit","params":{"point":[0,0,5],"time":"2024-06-21T11:00:00Z"}})",
       false},
      {R"({"id":-0,"method":"occupied","params":{"point":[0,0,5]}})", false},
      {R"({"id":"a\"b","method":"occupied","params":{"point":[0,0,5]}})", false},
      {R"({"id":1,"method":"sunlit","params":{"point":[0,0,5]}})", false},
      {R"({"id":1,"method":"occupied","params":{"point":[0,0,5],"time":0}})", false},
      {R"({"id":1,"method":"occupied","params":{"point":[0,0,5],"points":[]}})", false},
      {R"({"id":1,"method":"occupied","params":{"point":[0,0]}})", false},
      {R"({"id":1,"method":"occupied","params":{"point":[0,0,01]}})", false},
      {R"({"id":1,"method":"occupied","params":{"point":[0,0,1.]}})", false},
      {R"({"id":1,"method":"occupied","params":{"point":[0,0,1e999]}})", false},
      {R"({"id":1,"method":"occupied","params":{"point":[0,0,NaN]}})", false},
      {R"({"id":1,"method":"occupied","params":{"point":[0,0,1]},"extra":1})", false},
      {R"({"id":1,"id":2,"method":"occupied","params":{"point":[0,0,1]}})", false},
      {R"({"id":1,"method":"occupied","params":{"points":[[1,1,1],[1,1,1],[1,1,1],[1,1,1],[1,1,1]]}})",
       false},
      {R"({"id":1,"jsonrpc":"1.0","method":"occupied","params":{"point":[0,0,1]}})", false},
      {R"({"id":1,"method":"sunlit","params":{"point":[0,0,5],"time":"yesterday"}})", false},
      {R"({"id":1,"method":"clearance","params":{"point":[0,0,5]}})", false},
      {R"({"id":1,"method":"occupied","params":{"point":[0,0,5]}} trailing)", false},
      {R"({"id":1,"method":"occupied","params":{"point":[0,0,5]})", false},
      {"", false},
  };
  for (const auto& c : cases) {
    Dispatcher::Session s1, s2;
    const auto fast = detail::fast_reply(c.line, env, limits.max_batch_points);
    const auto general = d.handle_general(c.line, s1);
    if (c.must_be_fast) {
      ASSERT_TRUE(fast.has_value()) << c.line;
      // The general reply is a result, not an error, for these.
      EXPECT_TRUE(nlohmann::json::parse(general.reply).contains("result")) << general.reply;
    }
    if (fast) {
      EXPECT_EQ(*fast, general.reply) << c.line;
    }
    EXPECT_EQ(d.handle(c.line, s2).reply, general.reply) << c.line;
  }
}

TEST(FastPath, RandomPointsAgree) {
  BoxEnv env;
  const Dispatcher d(env, std::nullopt, Limits{});
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> u(-60, 60);
  for (int i = 0; i < 500; ++i) {
    nlohmann::json pts = nlohmann::json::array();
    for (int k = 0; k < 3; ++k) pts.push_back({u(rng), u(rng), u(rng) / 2 + 30});
    const nlohmann::json r = {
        {"id", i},
        {"method", i % 2 ? "sunlit" : "occupied"},
        {"params", i % 2 ? nlohmann::json{{"points", pts}, {"time", "2024-06-21T09:30:00+02:00"}}
                         : nlohmann::json{{"point", pts[0]}}}};
    const std::string line = r.dump();
    const auto fast = detail::fast_reply(line, env, 100000);
    Dispatcher::Session s;
    ASSERT_TRUE(fast.has_value()) << line;
    EXPECT_EQ(*fast, d.handle_general(line, s).reply) << line;
  }
}

}  // namespace
}  // namespace helio::server

namespace helio::server {
namespace {

TEST(FastPath, NumbersAreReadAsStrtodReadsThem) {
  // strtod rounds correctly (glibc); the fast reader must give the same bits.
  std::mt19937_64 rng(7);
  std::vector<std::string> texts = {"0",
                                    "-0",
                                    "0.1",
                                    "0.3",
                                    "123.456",
                                    "-512.34",
                                    "1e3",
                                    "2.5E-3",
                                    "9007199254740993",
                                    "123456789012345.6",
                                    "0.000000000000000000001",
                                    "1.7976931348623157e308",
                                    "5e-324",
                                    "-1.5e1"};
  std::uniform_int_distribution<long long> m(0, 999999999999999LL);
  std::uniform_int_distribution<int> k(0, 17);
  for (int i = 0; i < 20000; ++i) {
    std::string t = std::to_string(m(rng));
    const int f = k(rng);
    if (f > 0 && f < static_cast<int>(t.size()))
      t.insert(t.size() - static_cast<std::size_t>(f), 1, '.');
    if (i % 3 == 0) t.insert(t.begin(), '-');
    texts.push_back(t);
  }
  for (const auto& t : texts) {
    double v = 0;
    ASSERT_TRUE(detail::parse_json_number(t, v)) << t;
    const double expected = std::strtod(t.c_str(), nullptr);
    EXPECT_EQ(std::memcmp(&v, &expected, sizeof v), 0) << t << ": " << v << " vs " << expected;
  }
  double v = 0;
  for (const char* bad :
       {"", "-", "01", "1.", ".5", "+1", "1e", "1e+", "inf", "nan", "0x10", "1e999", "1 2"})
    EXPECT_FALSE(detail::parse_json_number(bad, v)) << bad;
}

/// An environment that answers sunlit for any time (no ephemeris that could refuse one), so
/// only the protocol's own validators stand between a bad time and an answer.
class AnyTimeEnv final : public shadow::Environment {
 public:
  Eigen::AlignedBox3d bounds() const override { return box_.bounds(); }
  shadow::Occupancy occupancy(const Eigen::Vector3d& p) const override { return box_.occupancy(p); }
  double clearance(const Eigen::Vector3d& p) const override { return box_.clearance(p); }
  bool sunlit(const Eigen::Vector3d& p, shadow::UtcTime) const override { return p.z() > 30; }
  double solar_power(const shadow::Pose&, shadow::UtcTime) const override { return 0; }
  shadow::SunPosition sun(shadow::UtcTime t) const override { return box_.sun(t); }

 private:
  BoxEnv box_;
};

TEST(FastPath, RefusesEveryTimeTheGeneralPathRefuses) {
  // The two paths share the time validator: POSIX seconds outside the years 1..9999 are
  // refused by both (the fast path declines, the general path answers -32602), even by an
  // environment that would answer for them.
  AnyTimeEnv env;
  const Dispatcher d(env, std::nullopt, Limits{});
  for (const char* t : {"253402300800", "-62135596801", "1e300", "-1e300", "1e19"}) {
    const std::string line =
        std::string(R"({"id":1,"method":"sunlit","params":{"point":[0,0,45],"time":)") + t + "}}";
    EXPECT_FALSE(detail::fast_reply(line, env, 100).has_value()) << line;
    Dispatcher::Session session;
    const auto reply = nlohmann::json::parse(d.handle(line, session).reply);
    EXPECT_EQ(reply["error"]["code"], error_code::kInvalidParams) << reply.dump();
  }
  for (const char* t :
       {"253402300799", "-62135596800", "0", "1718967600.25"}) {  // the range's ends
    const std::string line =
        std::string(R"({"id":1,"method":"sunlit","params":{"point":[0,0,45],"time":)") + t + "}}";
    const auto fast = detail::fast_reply(line, env, 100);
    ASSERT_TRUE(fast.has_value()) << line;
    EXPECT_EQ(*fast, R"({"id":1,"jsonrpc":"2.0","result":{"sunlit":true}})");
  }
}

}  // namespace
}  // namespace helio::server
