// `helio import` / `info` / `export` as a user runs them: exit codes, messages that name the
// file and the problem, and no bundle left behind after a failure.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <sys/wait.h>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>

namespace {

namespace fs = std::filesystem;
const fs::path kCities = fs::path(HELIO_ASSETS_DIR) / "cities";

struct CliRun {
  int exit_code;
  std::string output;  // stdout and stderr
};

CliRun run(const std::string& args) {
  const std::string cmd = std::string(HELIO_CLI_PATH) + " " + args + " 2>&1";
  CliRun r{-1, ""};
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), p)) r.output += buf.data();
  const int status = pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return r;
}

class ImportCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("helio_cli_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path write(const std::string& name, const std::string& content) {
    const auto p = dir_ / name;
    std::ofstream(p, std::ios::binary) << content;
    return p;
  }
  /// First half of a real file: truncated mid-structure.
  fs::path truncated(const fs::path& source, const std::string& name) {
    std::ifstream in(source, std::ios::binary);
    std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    return write(name, all.substr(0, all.size() / 2));
  }
  /// Asserts a failed import: non-zero exit, message names the file and `problem`, no bundle
  /// and no temporary directory left next to it.
  void expect_rejected(const fs::path& input, const std::string& problem,
                       const std::string& extra = "") {
    const auto out = dir_ / "bundle";
    const CliRun r = run("import " + input.string() + " --out " + out.string() + " " + extra);
    EXPECT_NE(r.exit_code, 0) << r.output;
    EXPECT_LT(r.exit_code, 128) << "crashed: " << r.output;
    EXPECT_NE(r.output.find(input.filename().string()), std::string::npos) << r.output;
    EXPECT_NE(r.output.find(problem), std::string::npos)
        << "expected '" << problem << "' in: " << r.output;
    EXPECT_FALSE(fs::exists(out));
    for (const auto& e : fs::directory_iterator(dir_)) {
      EXPECT_EQ(e.path().filename().string().find(".bundle."), std::string::npos)
          << "left behind: " << e.path();
    }
  }

  fs::path dir_;
};

TEST_F(ImportCli, ImportsBerlinAndInfoReportsIt) {
  const auto out = dir_ / "berlin";
  const CliRun r = run("import " + (kCities / "berlin/kreuzberg_3910_5817.gml").string() +
                       " --resolution 2 --out " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const char* f : {"metadata.json", "buildings.json", "mesh.ply", "occupancy.bt"}) {
    EXPECT_TRUE(fs::exists(out / f)) << f;
  }
  const CliRun info = run("info --json " + out.string());
  ASSERT_EQ(info.exit_code, 0) << info.output;
  const auto j = nlohmann::json::parse(info.output);
  EXPECT_EQ(j.at("buildings"), 166);
  EXPECT_EQ(j.at("crs"), "EPSG:25833");
  EXPECT_GT(j.at("triangles").get<int>(), 10000);
  EXPECT_EQ(j.at("resolution"), 2.0);
  for (const char* k : {"lat", "lon", "h"}) EXPECT_TRUE(j.at("origin").contains(k));
  const CliRun exp = run("export " + out.string() + " --out " + (dir_ / "berlin.glb").string());
  EXPECT_EQ(exp.exit_code, 0) << exp.output;
  EXPECT_GT(fs::file_size(dir_ / "berlin.glb"), 100000u);
}

TEST_F(ImportCli, EmptyFilesOfEveryFormat) {
  for (const char* name :
       {"empty.gml", "empty.city.json", "empty.osm", "empty.osm.pbf", "empty.obj"}) {
    SCOPED_TRACE(name);
    expect_rejected(write(name, ""), "empty", "--origin 52.5,13.4");
  }
}

TEST_F(ImportCli, TruncatedFilesOfEveryFormat) {
  expect_rejected(truncated(kCities / "berlin/kreuzberg_3910_5817.gml", "cut.gml"), "line");
  expect_rejected(truncated(kCities / "delft/delft.city.json", "cut.city.json"), "line");
  expect_rejected(truncated(kCities / "munich/munich_10.068_48.135_10.071_48.137.osm", "cut.osm"),
                  "");
  expect_rejected(truncated(kCities / "monaco/monaco.osm.pbf", "cut.osm.pbf"), "");
}

TEST_F(ImportCli, UnknownExtensionListsSupportedFormats) {
  expect_rejected(write("city.xyz", "1 2 3\n"), "supported");
}

TEST_F(ImportCli, WrongCrsIsRejected) {
  // Berlin's UTM metres read as latitude/longitude degrees.
  expect_rejected(kCities / "berlin/kreuzberg_3910_5817.gml", "CRS", "--crs EPSG:4326");
  expect_rejected(kCities / "berlin/kreuzberg_3910_5817.gml", "CRS", "--crs EPSG:12345678");
}

TEST_F(ImportCli, NanCoordinatesAreRejected) {
  // An OBJ cube with one NaN vertex, georeferenced by --origin.
  const auto obj =
      write("nan.obj",
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nv nan 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
            "f 1 2 3\nf 1 3 4\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\n");
  expect_rejected(obj, "finite", "--origin 52.5,13.4");
}

TEST_F(ImportCli, HugeCoordinatesAreRejected) {
  const auto obj = write("huge.obj", "v 0 0 0\nv 1e12 0 0\nv 0 1 0\nf 1 2 3\n");
  expect_rejected(obj, "", "--origin 52.5,13.4");
}

TEST_F(ImportCli, MeshWithoutGeoreferenceNeedsCrsOrOrigin) {
  const auto obj = write("cube.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  expect_rejected(obj, "--origin");
}

TEST_F(ImportCli, FailedImportKeepsAnExistingBundle) {
  // A good bundle, then a failed re-import onto the same path: the old bundle survives.
  const auto out = dir_ / "keep";
  ASSERT_EQ(
      run("import " + (kCities / "small/delft-citygml2.xml").string() + " --out " + out.string())
          .exit_code,
      0);
  const auto before = fs::last_write_time(out / "metadata.json");
  const CliRun r =
      run("import " + write("bad.gml", "<CityModel>").string() + " --out " + out.string());
  EXPECT_NE(r.exit_code, 0);
  ASSERT_TRUE(fs::exists(out / "metadata.json"));
  EXPECT_EQ(fs::last_write_time(out / "metadata.json"), before);
}

TEST_F(ImportCli, InfoOnSomethingElseFails) {
  const CliRun r = run("info " + dir_.string());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("not a city bundle"), std::string::npos) << r.output;
  const CliRun r2 = run("info " + write("garbage.atlas", "HELIOATL garbage").string());
  EXPECT_NE(r2.exit_code, 0);
  EXPECT_LT(r2.exit_code, 128) << r2.output;
}

TEST_F(ImportCli, EveryCommandHasHelp) {
  for (const char* cmd :
       {"import", "info", "export", "sun", "atlas", "sunhours", "shadow-volumes"}) {
    const CliRun r = run(std::string(cmd) + " --help");
    EXPECT_EQ(r.exit_code, 0) << cmd;
    EXPECT_NE(r.output.find("--"), std::string::npos) << cmd;
  }
}

}  // namespace
