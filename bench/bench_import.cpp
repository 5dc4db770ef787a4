// Import benchmark driver: read + georeference + voxelise real cities, time and peak memory,
// with OctoMap's own per-voxel insertion (updateNode) as the baseline, side by side.
//
// Each case runs in a forked child so that its peak resident memory is its own.
// Usage: bench_import [--quick]   (--quick skips Monaco)
#include "helio/mapping/bundle.hpp"
#include "helio/mapping/georeference.hpp"
#include "helio/mapping/importers.hpp"
#include "helio/mapping/occupancy.hpp"
#include "helio/mapping/validation.hpp"

#include <octomap/OcTree.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <iostream>
#include <string>

namespace {

namespace fs = std::filesystem;
using helio::mapping::CityBundle;

struct Case {
  std::string name;
  fs::path file;
  double resolution;
  bool baseline;  // OctoMap updateNode per voxel instead of the bulk construction
};

/// Runs `work` in a child; returns false if the child failed. Prints one table row.
bool run_case(const Case& c) {
  int pipe_fd[2];
  if (pipe(pipe_fd) != 0) return false;
  std::fflush(stdout);  // the child must not inherit unflushed output
  const pid_t pid = fork();
  if (pid == 0) {
    close(pipe_fd[0]);
    double seconds = 0;
    std::size_t nodes = 0;
    try {
      const auto t0 = std::chrono::steady_clock::now();
      helio::mapping::ImportRequest req;
      req.sources = {c.file};
      req.voxelize.resolution_m = c.resolution;
      if (!c.baseline) {
        const CityBundle b = helio::mapping::import_city(req);
        nodes = b.occupancy->tree().size();
      } else {
        // The same import, with the occupancy built by OctoMap's own insertion path.
        CityBundle b = helio::mapping::import_city(req);
        const auto t1 = std::chrono::steady_clock::now();
        auto vo = req.voxelize;
        vo.ground_z_m = 0;
        auto tree = helio::mapping::voxelize_with_update_node(b.buildings, vo);
        nodes = tree->size();
        // Report import time minus the bulk voxelisation it also did: time the bulk step.
        const auto t2 = std::chrono::steady_clock::now();
        helio::mapping::voxelize(b.buildings, vo);
        const auto t3 = std::chrono::steady_clock::now();
        seconds = std::chrono::duration<double>(t1 - t0).count() -
                  std::chrono::duration<double>(t3 - t2).count() +
                  std::chrono::duration<double>(t2 - t1).count();
      }
      if (!c.baseline)
        seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    } catch (const std::exception& e) {
      std::fprintf(stderr, "%s: %s\n", c.name.c_str(), e.what());
      _exit(1);
    }
    char line[256];
    std::snprintf(line, sizeof line, "%.3f %zu\n", seconds, nodes);
    if (write(pipe_fd[1], line, std::strlen(line)) < 0) _exit(1);
    _exit(0);
  }
  close(pipe_fd[1]);
  char buf[256] = {0};
  const ssize_t n = read(pipe_fd[0], buf, sizeof buf - 1);
  close(pipe_fd[0]);
  int status = 0;
  struct rusage ru {};
  wait4(pid, &status, 0, &ru);
  if (n <= 0 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::printf("| %-34s | failed |\n", c.name.c_str());
    return false;
  }
  double seconds = 0;
  std::size_t nodes = 0;
  std::sscanf(buf, "%lf %zu", &seconds, &nodes);
  std::printf("| %-34s | %8.2f | %9.0f | %10zu |\n", c.name.c_str(), seconds,
              static_cast<double>(ru.ru_maxrss) / 1024.0, nodes);
  std::fflush(stdout);
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  const bool quick = argc > 1 && std::string(argv[1]) == "--quick";
  const fs::path cities = fs::path(HELIO_ASSETS_DIR) / "cities";
  const fs::path berlin = cities / "berlin/kreuzberg_3910_5817.gml";
  const fs::path monaco = cities / "monaco/monaco.osm.pbf";
  std::vector<Case> cases = {
      {"Berlin 1 m (bulk OcTree)", berlin, 1.0, false},
      {"Berlin 1 m (baseline: updateNode)", berlin, 1.0, true},
      {"Berlin 0.5 m (bulk OcTree)", berlin, 0.5, false},
  };
  // The baseline at 0.5 m (390 million updateNode calls, about 8x the 1 m run's 3 GiB) and
  // on Monaco (6.7 billion cells) does not fit this machine; it is not run.
  if (!quick) cases.push_back({"Monaco 1 m (bulk OcTree)", monaco, 1.0, false});
  std::printf("| case                               | time (s) | peak (MiB) | tree nodes |\n");
  std::printf("|---|---|---|---|\n");
  bool ok = true;
  for (const auto& c : cases) ok &= run_case(c);
  return ok ? 0 : 1;
}
