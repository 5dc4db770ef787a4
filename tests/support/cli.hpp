// Running the `helio` program (HELIO_CLI_PATH) from a test as a user runs it: one shell
// command line, its exit code, and what it wrote to stdout and stderr.
#pragma once

#include <filesystem>
#include <string>

namespace helio::test {

struct CliRun {
  int exit_code = -1;  ///< the exit status; 128 + signal number when a signal ended it
  std::string out;     ///< stdout
  std::string err;     ///< stderr
  std::string output;  ///< stdout and stderr interleaved in the order they were read
};

/// Runs `helio ARGS` through /bin/sh (so ARGS may hold quotes and redirections) in `cwd`, or in
/// this process's working directory when `cwd` is empty, and waits for it to end.
CliRun run_cli(const std::string& args, const std::filesystem::path& cwd = {});

}  // namespace helio::test
