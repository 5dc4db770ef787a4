#include "cli.hpp"

#include <poll.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <stdexcept>
#include <string>

namespace helio::test {
namespace {

/// Exit code of an execl that failed in the child (the shell's "command not found").
constexpr int kExecFailed = 127;
/// What the shell and the tests take as "ended by signal N": 128 + N.
constexpr int kSignalBase = 128;

struct Pipe {
  int read_fd = -1;
  int write_fd = -1;
};

Pipe make_pipe() {
  int fds[2];
  if (::pipe(fds) != 0) throw std::runtime_error("run_cli: pipe failed");
  return {fds[0], fds[1]};
}

/// In the child: stdout and stderr onto the pipes, into `cwd`, then the shell.
[[noreturn]] void exec_child(const std::string& command, const std::filesystem::path& cwd,
                             const Pipe& out, const Pipe& err) {
  ::dup2(out.write_fd, STDOUT_FILENO);
  ::dup2(err.write_fd, STDERR_FILENO);
  for (const int fd : {out.read_fd, out.write_fd, err.read_fd, err.write_fd}) ::close(fd);
  if (!cwd.empty() && ::chdir(cwd.c_str()) != 0) ::_exit(kExecFailed);
  ::execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
  ::_exit(kExecFailed);
}

/// Reads both pipes until both are closed, appending to `out`/`err` and to `output` in the order
/// the bytes arrive (polling both, so a child that fills one pipe never blocks on it).
void drain(int out_fd, int err_fd, CliRun& r) {
  std::array<pollfd, 2> fds{pollfd{out_fd, POLLIN, 0}, pollfd{err_fd, POLLIN, 0}};
  std::array<std::string*, 2> sinks{&r.out, &r.err};
  std::array<char, 4096> buf{};
  int open_pipes = 2;
  while (open_pipes > 0) {
    if (::poll(fds.data(), fds.size(), -1) < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error("run_cli: poll failed");
    }
    for (std::size_t i = 0; i < fds.size(); ++i) {
      if (fds[i].fd < 0 || fds[i].revents == 0) continue;
      const ssize_t n = ::read(fds[i].fd, buf.data(), buf.size());
      if (n > 0) {
        sinks[i]->append(buf.data(), static_cast<std::size_t>(n));
        r.output.append(buf.data(), static_cast<std::size_t>(n));
      } else if (n == 0 || errno != EINTR) {
        ::close(fds[i].fd);
        fds[i].fd = -1;  // poll ignores negative descriptors
        --open_pipes;
      }
    }
  }
}

}  // namespace

CliRun run_cli(const std::string& args, const std::filesystem::path& cwd) {
  const std::string command = std::string(HELIO_CLI_PATH) + " " + args;
  const Pipe out = make_pipe();
  const Pipe err = make_pipe();
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error("run_cli: fork failed");
  if (pid == 0) exec_child(command, cwd, out, err);
  ::close(out.write_fd);
  ::close(err.write_fd);
  CliRun r;
  drain(out.read_fd, err.read_fd, r);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) throw std::runtime_error("run_cli: waitpid failed");
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : kSignalBase + WTERMSIG(status);
  return r;
}

}  // namespace helio::test
