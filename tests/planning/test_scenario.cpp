// `helio plan` end to end (HELIO_CLI_PATH): outputs on the report scene, bad scenarios,
// the MovingAI quick form against a hand-computed shortest path, and --compare's ordering.
// Also the scenario parser's compatibility with the report scenes.
#include "helio/mapping/errors.hpp"
#include "helio/planning/scenario.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>

namespace fs = std::filesystem;
using nlohmann::json;
using namespace helio::planning;

namespace {

struct Run {
  int code = -1;
  std::string output;  ///< stdout and stderr
};

Run run(const std::string& args) {
  Run r;
  const std::string cmd = std::string(HELIO_CLI_PATH) + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  std::size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.output.append(buf, n);
  const int st = pclose(p);
  r.code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

std::string slurp(const fs::path& f) {
  std::ifstream in(f);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

fs::path temp_dir(const std::string& name) {
  const auto d = fs::temp_directory_path() /
                 ("helio_test_scenario_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

const std::string kReport = std::string(HELIO_ASSETS_DIR) + "/scenarios/report_energy_urban.json";

/// The report scene's JSON with `edit` applied, written to dir/name.
std::string edited_report(const fs::path& dir, const std::string& name,
                          const std::function<void(json&)>& edit) {
  json j = json::parse(slurp(kReport));
  edit(j);
  const auto f = dir / name;
  std::ofstream(f) << j.dump(2);
  return f.string();
}

}  // namespace

TEST(Scenario, ReportScenesParse) {
  for (const char* f :
       {"report_energy_urban.json", "report_privacy_2d.json", "report_privacy_3d.json"}) {
    const auto s = load_mission_scenario(std::string(HELIO_ASSETS_DIR) + "/scenarios/" + f);
    ASSERT_TRUE(s.prisms.has_value()) << f;
    const auto w = prism_world(*s.prisms);
    const auto r = make_request(s, w);
    EXPECT_EQ(r.objective, Objective::Energy);
  }
  const auto s = load_mission_scenario(kReport);
  EXPECT_EQ(s.prisms->prisms.size(), 8u);
  ASSERT_TRUE(s.prisms->sun_point.has_value());
  EXPECT_TRUE(s.prisms->sun_point->isApprox(Eigen::Vector3d(250, 800, 1800)));
  EXPECT_EQ(s.request.vehicle.battery_min_j, 50);
  EXPECT_EQ(s.request.resolution_m, 5);
  const auto r = make_request(s, prism_world(*s.prisms));
  EXPECT_TRUE(r.start.isApprox(Eigen::Vector3d(20, 160, 40)));
  EXPECT_TRUE(r.goal.isApprox(Eigen::Vector3d(620, 160, 40)));
}

TEST(Scenario, IsoDepartureAndPlannerFields) {
  const std::string text = R"({
    "bounds": {"min": [0,0,0], "max": [100,100,50]}, "sun": {"direction": [0,0,1]},
    "planning": {"objective": "time", "planner": "time_heuristic", "max_labels": 1000},
    "mission": {"start": [5,5,40], "goal": [95,95,40], "departure": "2026-06-21T16:00+02:00"}})";
  const auto s = parse_mission_scenario(json::parse(text), "inline", ".");
  // 2026-06-21T14:00Z: 20625 days after 1970-01-01 (56 years, 14 of them leap years:
  // 56*365 + 14 = 20454 days to 2026-01-01, + 171 days to June 21) * 86400 + 14 h.
  EXPECT_EQ(s.request.departure.unix_s, (20454.0 + 171) * 86400 + 14 * 3600);
  EXPECT_EQ(s.request.objective, Objective::Time);
  EXPECT_EQ(s.request.planner, "time_heuristic");
  EXPECT_EQ(s.request.limits.max_labels, 1000u);
  // Geographic points need a georeference.
  const std::string geo = R"({
    "bounds": {"min": [0,0,0], "max": [100,100,50]}, "sun": {"direction": [0,0,1]},
    "mission": {"start": {"lat": 52.5, "lon": 13.4, "h": 40}, "goal": [95,95,40]}})";
  const auto g = parse_mission_scenario(json::parse(geo), "inline", ".");
  EXPECT_THROW(make_request(g, prism_world(*g.prisms)), helio::RangeError);
}

TEST(Scenario, CliWritesAllFilesOnTheReportScene) {
  const auto out = temp_dir("report");
  const auto r = run("plan " + kReport + " --out " + (out / "o").string());
  ASSERT_EQ(r.code, 0) << r.output;
  for (const char* f : {"path.geojson", "path.csv", "summary.json", "top_view.svg", "side_view.svg",
                        "timeline.svg"})
    EXPECT_TRUE(fs::exists(out / "o" / f)) << f;
  const json s = json::parse(slurp(out / "o" / "summary.json"));
  for (const char* k : {"status", "reason", "planner", "objective", "path", "summary"})
    EXPECT_TRUE(s.contains(k)) << k;
  for (const char* k : {"flight_time_s", "path_length_m", "energy_used_j", "solar_gained_j",
                        "net_energy_j", "battery_min_j", "battery_final_j", "feasible",
                        "time_in_shadow_s", "nodes_expanded", "planning_time_ms"})
    EXPECT_TRUE(s["summary"].contains(k)) << k;
  EXPECT_EQ(s["status"], "found");
  EXPECT_EQ(s["planner"], "energy_optimal");
  // The path starts and ends at the lattice nodes nearest to the mission's points (20, 160, 40)
  // and (620, 160, 40): within half a 5 m cell on each axis.
  const auto& path = s["path"];
  ASSERT_GE(path.size(), 2u);
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(path.front()["position"][a].get<double>(), (std::array{20, 160, 40})[a],
                2.5 + 1e-9);
    EXPECT_NEAR(path.back()["position"][a].get<double>(), (std::array{620, 160, 40})[a],
                2.5 + 1e-9);
  }
  // CSV: header and one row per vertex.
  std::istringstream csv(slurp(out / "o" / "path.csv"));
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "t,x,y,z,battery,sunlit,power");
  std::size_t rows = 0;
  while (std::getline(csv, line)) rows += line.empty() ? 0 : 1;
  EXPECT_EQ(rows, path.size());
  // GeoJSON of a synthetic scene: local coordinates, said so.
  const json g = json::parse(slurp(out / "o" / "path.geojson"));
  EXPECT_EQ(g["type"], "FeatureCollection");
  const auto& f = g["features"][0];
  EXPECT_EQ(f["geometry"]["type"], "LineString");
  EXPECT_NE(f["properties"]["frame"].get<std::string>().find("local"), std::string::npos);
  EXPECT_EQ(f["geometry"]["coordinates"].size(), path.size());
  EXPECT_NE(slurp(out / "o" / "top_view.svg").find("<svg"), std::string::npos);
  // No temporary files left behind.
  for (const auto& e : fs::directory_iterator(out / "o"))
    EXPECT_EQ(e.path().filename().string().find("tmp"), std::string::npos) << e.path();
  fs::remove_all(out);
}

TEST(Scenario, CliRejectsBadScenariosNamingTheProblem) {
  const auto dir = temp_dir("bad");
  struct Case {
    std::string file, expect;
  };
  std::vector<Case> cases;
  cases.push_back(
      {edited_report(dir, "emin.json", [](json& j) { j["vehicle"]["battery_min_j"] = 800; }),
       "battery_min_j"});
  cases.push_back(
      {edited_report(dir, "planner.json", [](json& j) { j["planning"]["planner"] = "warp_drive"; }),
       "unknown planner 'warp_drive'"});
  cases.push_back({edited_report(dir, "key.json", [](json& j) { j["mision"] = json::object(); }),
                   "key.json: mision: unknown key (allowed: "});
  {
    const auto f = dir / "malformed.json";
    std::ofstream(f)
        << "{\n  \"name\": \"x\",\n  \"bounds\": {\"min\": [0,0,0] \"max\": [1,1,1]}\n}\n";
    cases.push_back({f.string(), "line 3"});
  }
  for (const auto& c : cases) {
    const auto r = run("plan " + c.file + " --out " + (dir / "o").string());
    EXPECT_NE(r.code, 0) << c.file;
    EXPECT_NE(r.output.find(c.expect), std::string::npos) << c.file << ": " << r.output;
    EXPECT_NE(r.output.find(fs::path(c.file).filename().string()), std::string::npos) << r.output;
  }
  EXPECT_FALSE(fs::exists(dir / "o" / "summary.json"));
  // An unknown planner on the command line too.
  const auto p = run("plan " + kReport + " --planner warp_drive --out " + (dir / "o").string());
  EXPECT_NE(p.code, 0);
  EXPECT_NE(p.output.find("warp_drive"), std::string::npos);
  fs::remove_all(dir);
}

// One way to fail: a start in a building or a goal outside the map is a plan status
// (printed, exit code 1, status in summary.json), not a load error.
TEST(Scenario, OccupiedEndpointsAreStatusesNotErrors) {
  const auto dir = temp_dir("occupied");
  struct Case {
    std::string file, status, reason;
  };
  // Prism 0 of the report scene is [100,160] x [170,230] x [0,180]; the map is 640 x 320 m.
  const std::vector<Case> cases = {
      {edited_report(dir, "inside.json",
                     [](json& j) {
                       j["mission"]["start"] = {130, 200, 40};
                     }),
       "start_occupied", "start (130, 200, 40) is inside a building"},
      {edited_report(dir, "outside.json",
                     [](json& j) {
                       j["mission"]["goal"] = {700, 160, 40};
                     }),
       "goal_occupied", "goal (700, 160, 40) is outside the map"},
      {edited_report(dir, "band.json",
                     [](json& j) {
                       j["mission"]["goal"] = {620, 160, 30};
                     }),
       "goal_occupied", "is outside the altitude band"},
  };
  for (const auto& c : cases) {
    const auto out = dir / ("o_" + fs::path(c.file).stem().string());
    const auto r = run("plan " + c.file + " --out " + out.string());
    EXPECT_EQ(r.code, 1) << c.file << ": " << r.output;
    EXPECT_NE(r.output.find(c.status), std::string::npos) << r.output;
    EXPECT_NE(r.output.find(c.reason), std::string::npos) << r.output;
    const json summary = json::parse(slurp(out / "summary.json"));
    EXPECT_EQ(summary.at("status"), c.status);
    EXPECT_TRUE(summary.at("path").empty());
  }
  fs::remove_all(dir);
}

TEST(Scenario, NoPathIsStatusAndExitCodeOne) {
  const auto dir = temp_dir("nopath");
  // A wall across the whole map (x 300..320, all y, up to the top): start and goal separated.
  const auto f = edited_report(dir, "wall.json", [](json& j) {
    j["prisms"].push_back({{"min", {300, 0, 0}}, {"max", {320, 320, 220}}});
    j["planning"]["planner"] = "astar";
  });
  const auto r = run("plan " + f + " --out " + (dir / "o").string());
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("no_path"), std::string::npos) << r.output;
  fs::remove_all(dir);
}

TEST(Scenario, MovingAiQuickFormShortestPath) {
  const std::string map = std::string(HELIO_TEST_DATA_DIR) + "/movingai/wall_gap.3dmap";
  // Map 5 x 4 x 2 cells; a wall at x = 2 for y = 0..2, both layers; the only gap is (2, 3, *).
  // From (0,0,0) to (4,0,0): every path crosses x = 2 through cell (2,3,z). Entering it from
  // x = 1 diagonally would cut the wall's corner (2,2), which the lattice forbids, so the path
  // passes (1,3) -> (2,3) -> (3,3) (cost 2). (0,0) -> (1,3): octile distance 1 diagonal + 2
  // straight = sqrt(2) + 2, free of obstacles; likewise (3,3) -> (4,0). Moving up a layer only
  // adds length. Total = 2 (sqrt(2) + 2) + 2 = 6 + 2 sqrt(2) = 8.828427 cells (1 m cells).
  const double want = 6 + 2 * std::sqrt(2.0);
  const auto r = run("plan --map " + map + " --start 0,0,0 --goal 4,0,0 --json");
  ASSERT_EQ(r.code, 0) << r.output;
  const json j = json::parse(r.output);
  EXPECT_EQ(j["status"], "found");
  EXPECT_EQ(j["planner"], "astar");
  EXPECT_NEAR(j["summary"]["path_length_m"].get<double>(), want, 1e-9);
  // Queries file: the same query, then a goal inside the wall (a status, not an error).
  const auto q = run("plan --map " + map + " --queries " + std::string(HELIO_TEST_DATA_DIR) +
                     "/movingai/queries.txt --planner dijkstra");
  EXPECT_EQ(q.code, 1) << q.output;  // not every query found a path
  std::istringstream lines(q.output);
  std::string l1, l2;
  std::getline(lines, l1);
  std::getline(lines, l2);
  const json a = json::parse(l1), b = json::parse(l2);
  EXPECT_NEAR(a["summary"]["path_length_m"].get<double>(), want, 1e-9);
  EXPECT_EQ(a["query"], 0);
  EXPECT_EQ(b["status"], "goal_occupied");
  // A malformed voxel file names its line.
  const auto dir = temp_dir("movingai");
  std::ofstream(dir / "bad.3dmap") << "voxel 3 3 3\n0 0 0\n1 x 2\n";
  const auto bad =
      run("plan --map " + (dir / "bad.3dmap").string() + " --start 0,0,0 --goal 2,2,2");
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.output.find("bad.3dmap:3"), std::string::npos) << bad.output;
  fs::remove_all(dir);
}

TEST(Scenario, CompareKeepsTheReportOrdering) {
  const auto out = temp_dir("compare");
  const auto r = run("plan " + kReport + " --compare --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("energy_optimal"), std::string::npos);
  EXPECT_TRUE(fs::exists(out / "compare.svg"));
  const json list = json::parse(slurp(out / "compare.json"));
  ASSERT_TRUE(list.is_array());
  std::map<std::string, json> by;
  for (const auto& s : list) by[s["planner"].get<std::string>()] = s;
  for (const char* p : {"energy_optimal", "time_optimal", "time_heuristic", "astar",
                        "smoothed_astar", "rrt", "rrtstar"})
    ASSERT_TRUE(by.count(p)) << p;
  const auto& e = by["energy_optimal"]["summary"];
  ASSERT_EQ(by["energy_optimal"]["status"], "found");
  // Energy-optimal arrives with the most battery of every planner that found a path.
  for (const auto& [name, s] : by) {
    if (s["status"] != "found") continue;
    EXPECT_GE(e["battery_final_j"].get<double>(),
              s["summary"]["battery_final_j"].get<double>() - 1e-9)
        << name;
  }
  EXPECT_TRUE(e["feasible"].get<bool>());
  const auto& t = by["time_optimal"]["summary"];
  EXPECT_TRUE(t["feasible"].get<bool>());
  EXPECT_LE(t["flight_time_s"].get<double>(), e["flight_time_s"].get<double>() + 1e-9);
  const auto& a = by["smoothed_astar"]["summary"];
  EXPECT_LE(a["flight_time_s"].get<double>(), t["flight_time_s"].get<double>() + 1e-9);
  EXPECT_FALSE(a["feasible"].get<bool>());
  fs::remove_all(out);
}
