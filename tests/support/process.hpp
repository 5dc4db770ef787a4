// `helio ARGS` as a child process that keeps running (a server): its stdout read line by
// line with a timeout, its stderr in a file. For tests that talk to what it serves.
#pragma once

#include <sys/types.h>

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace helio::test {

class HelioProcess {
 public:
  /// Starts HELIO_CLI_PATH with `args`, its stderr written to `stderr_file`.
  HelioProcess(const std::vector<std::string>& args, std::filesystem::path stderr_file);
  /// SIGKILL if still running.
  ~HelioProcess();
  HelioProcess(const HelioProcess&) = delete;
  HelioProcess& operator=(const HelioProcess&) = delete;

  /// The next stdout line within `timeout_s`, or nullopt (end of output or timeout).
  std::optional<std::string> line(double timeout_s = 30.0);
  void signal(int sig);
  /// Exit status after waiting at most `timeout_s`; -1 when it did not exit normally in time.
  int wait(double timeout_s = 30.0);
  /// SIGTERM, then wait().
  int terminate(double timeout_s = 30.0);
  /// What it wrote to stderr so far.
  std::string err() const;

 private:
  pid_t pid_ = -1;
  int out_ = -1;
  std::string buf_;
  std::filesystem::path err_;
  bool exited_ = false;
};

}  // namespace helio::test
