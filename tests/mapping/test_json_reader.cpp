// The strict JSON reader: unknown keys, wrong types and out-of-range values are rejected, and
// every message names the source and the field's full path.
#include "helio/mapping/errors.hpp"
#include "helio/mapping/json_reader.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

using nlohmann::json;

namespace {

template <class E, class F>
std::string message_of(F f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  return "(no exception)";
}

}  // namespace

TEST(JsonReader, UnknownKeyNamesItsPathAndTheAllowedKeys) {
  const json j = json::parse(R"({"mission": {"vehicle": {"speed": 3}}})");
  const helio::JsonReader root(j, "scenario.json", "", {"mission"});
  const auto m = message_of<helio::InputError>([&] {
    (void)root.object("mission", {"vehicle"})
        .object("vehicle", {"speed_mps", "battery_capacity_j"});
  });
  EXPECT_EQ(
      m,
      "scenario.json: mission.vehicle.speed: unknown key (allowed: speed_mps, battery_capacity_j)");
}

TEST(JsonReader, WrongTypesAreInputErrorsNamingThePath) {
  const json j = json::parse(R"({"a": "x", "b": [1, 2], "c": 3, "d": {"e": [1, "y", 3]}})");
  const helio::JsonReader r(j, "f.json", "root", {"a", "b", "c", "d"});
  double x = 0;
  std::string s;
  Eigen::Vector3d v;
  EXPECT_EQ(message_of<helio::InputError>([&] { r.read("a", x); }),
            "f.json: root.a: must be a number");
  EXPECT_EQ(message_of<helio::InputError>([&] { r.read("b", v); }),
            "f.json: root.b: must be [x, y, z] (3 numbers)");
  EXPECT_EQ(message_of<helio::InputError>([&] { r.read("c", s); }),
            "f.json: root.c: must be a string");
  EXPECT_EQ(message_of<helio::InputError>([&] { (void)r.object("c", {}); }),
            "f.json: root.c: must be an object");
  EXPECT_EQ(message_of<helio::InputError>([&] { r.object("d", {"e"}).read("e", v); }),
            "f.json: root.d.e[1]: must be a number");
}

TEST(JsonReader, OutOfRangeIsRangeErrorNamingThePathAndTheRule) {
  const json j = json::parse(R"({"battery_capacity_j": -5, "n": 2.5, "mode": "fast", "ok": 0.5})");
  const helio::JsonReader r(j, "scenario.json", "mission.vehicle",
                            {"battery_capacity_j", "n", "mode", "ok"});
  double x = 0;
  int n = 0;
  int mode = 0;
  EXPECT_EQ(message_of<helio::RangeError>(
                [&] { r.read("battery_capacity_j", x, helio::JsonRange::positive()); }),
            "scenario.json: mission.vehicle.battery_capacity_j: must be > 0 (got -5)");
  EXPECT_EQ(message_of<helio::RangeError>([&] { r.read_integer("n", n, 0, 10); }),
            "scenario.json: mission.vehicle.n: must be an integer in [0, 10]");
  EXPECT_EQ(message_of<helio::RangeError>([&] {
              r.read_choice("mode", mode, {{"slow", 1}, {"safe", 2}});
            }),
            "scenario.json: mission.vehicle.mode: must be one of \"slow\", \"safe\", got \"fast\"");
  EXPECT_TRUE(r.read("ok", x, helio::JsonRange::closed(0, 1)));
  EXPECT_EQ(x, 0.5);
  // Absent keys keep the value and say so.
  x = 7;
  const json empty = json::object();
  const helio::JsonReader e(empty, "s", "", {"a"});
  EXPECT_FALSE(e.read("a", x));
  EXPECT_EQ(x, 7);
  EXPECT_EQ(message_of<helio::InputError>([&] { (void)e.require("a"); }),
            "s: a: missing (required)");
}

namespace {

struct Gimbal {
  double pitch_deg = 0;
  int steps = 1;
  bool locked = false;
};
struct Rig {
  std::string name = "none";
  Gimbal gimbal;
};

const std::vector<helio::JsonField<Gimbal>> kGimbalFields{
    helio::json_field<&Gimbal::pitch_deg>("pitch_deg", helio::JsonRange::closed(-90, 90)),
    helio::json_field<&Gimbal::steps>("steps"), helio::json_field<&Gimbal::locked>("locked")};

const std::vector<helio::JsonField<Rig>> kRigFields{
    helio::json_field<&Rig::name>("name"),
    helio::object_field<&Rig::gimbal, kGimbalFields>("gimbal")};

Rig read_rig(const char* text) {
  const json j = json::parse(text);
  const helio::JsonReader r(j, "rig.json", "", helio::keys_of(kRigFields));
  Rig rig;
  helio::read_fields(r, kRigFields, rig);
  return rig;
}

}  // namespace

TEST(JsonReader, FieldTablesGiveTheAllowedKeysAndTheReads) {
  const Rig rig = read_rig(R"({"name": "left", "gimbal": {"pitch_deg": -30, "steps": 4}})");
  EXPECT_EQ(rig.name, "left");
  EXPECT_EQ(rig.gimbal.pitch_deg, -30);
  EXPECT_EQ(rig.gimbal.steps, 4);
  EXPECT_FALSE(rig.gimbal.locked);  // absent: the default stays
  // A key not in the table is unknown; a row's range and the member's type are checked.
  EXPECT_EQ(message_of<helio::InputError>([] { read_rig(R"({"gimbal": {"yaw_deg": 1}})"); }),
            "rig.json: gimbal.yaw_deg: unknown key (allowed: pitch_deg, steps, locked)");
  EXPECT_EQ(message_of<helio::RangeError>([] { read_rig(R"({"gimbal": {"pitch_deg": 95}})"); }),
            "rig.json: gimbal.pitch_deg: must be in [-90, 90] (got 95)");
  EXPECT_NE(message_of<helio::RangeError>([] {
              read_rig(R"({"gimbal": {"steps": 2.5}})");
            }).find("rig.json: gimbal.steps: must be an integer"),
            std::string::npos);
  EXPECT_EQ(message_of<helio::InputError>([] { read_rig(R"({"gimbal": {"locked": 1}})"); }),
            "rig.json: gimbal.locked: must be true or false");
}

TEST(JsonReader, JsonFileErrorsNameTheFile) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path();
  const std::filesystem::path missing = dir / "helio_no_such_file.json";
  EXPECT_EQ(message_of<helio::InputError>([&] { helio::read_json_file(missing); }),
            missing.string() + ": cannot open file");
  const std::filesystem::path bad = dir / ("helio_bad_" + std::to_string(::getpid()) + ".json");
  std::ofstream(bad) << "{\"a\": [1, 2}";
  const std::string m = message_of<helio::InputError>([&] { helio::read_json_file(bad); });
  std::filesystem::remove(bad);
  EXPECT_EQ(m.rfind(bad.string() + ": malformed JSON: ", 0), 0u) << m;
  EXPECT_NE(m.find("line 1"), std::string::npos) << m;
}
