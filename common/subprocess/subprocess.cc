#include "common/subprocess/subprocess.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/status/status_macros.h"

namespace svbrdf::common {

std::string SubprocessResult::TailText() const { return absl::StrJoin(tail, "\n"); }

bool CanExecute(const std::string& program) {
  if (program.empty()) return false;
  if (program.find('/') != std::string::npos) return ::access(program.c_str(), X_OK) == 0;
  const char* path = std::getenv("PATH");
  for (absl::string_view dir : absl::StrSplit(path ? path : "/usr/bin:/bin", ':')) {
    const std::string candidate = absl::StrCat(dir.empty() ? "." : dir, "/", program);
    if (::access(candidate.c_str(), X_OK) == 0) return true;
  }
  return false;
}

absl::StatusOr<SubprocessResult> RunSubprocess(const SubprocessOptions& options) {
  if (options.argv.empty()) return absl::InvalidArgumentError("RunSubprocess: empty argv");
  int fds[2];
  if (pipe2(fds, O_CLOEXEC) != 0) {
    return absl::InternalError(absl::StrCat("pipe failed: ", std::strerror(errno)));
  }
  // Report exec failures through a second close-on-exec pipe: EOF means exec succeeded.
  int exec_fds[2];
  if (pipe2(exec_fds, O_CLOEXEC) != 0) {
    close(fds[0]);
    close(fds[1]);
    return absl::InternalError(absl::StrCat("pipe failed: ", std::strerror(errno)));
  }
  std::vector<char*> argv;
  for (const std::string& a : options.argv) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  // The child's environment, built before fork (setenv is not safe in a forked child).
  std::vector<std::string> env_storage;
  for (char** e = environ; *e != nullptr; ++e) {
    const std::string entry = *e;
    const std::string name = entry.substr(0, entry.find('='));
    bool overridden = false;
    for (const std::string& set : options.env) overridden |= set.substr(0, set.find('=')) == name;
    if (!overridden) env_storage.push_back(entry);
  }
  env_storage.insert(env_storage.end(), options.env.begin(), options.env.end());
  std::vector<char*> envp;
  for (const std::string& e : env_storage) envp.push_back(const_cast<char*>(e.c_str()));
  envp.push_back(nullptr);
  const auto start = std::chrono::steady_clock::now();
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) {
    return MarkRetryable(
        absl::ResourceExhaustedError(absl::StrCat("fork failed: ", std::strerror(errno))));
  }
  if (pid == 0) {
    setpgid(0, 0);  // own process group, so that cancel reaches the program's children too
    // A parent killed with SIGKILL cannot end the group: the kernel does (the forking thread
    // waits for the child, so it outlives it). Checked again in case the parent died already.
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (getppid() != parent) _exit(127);
    dup2(fds[1], STDOUT_FILENO);
    dup2(fds[1], STDERR_FILENO);
    if (!options.working_dir.empty() && chdir(options.working_dir.c_str()) != 0) {
      const int err = errno;
      (void)!write(exec_fds[1], &err, sizeof(err));
      _exit(127);
    }
    execvpe(argv[0], argv.data(), envp.data());
    const int err = errno;
    (void)!write(exec_fds[1], &err, sizeof(err));
    _exit(127);
  }
  setpgid(pid, pid);  // also from the parent, to win the race with an early kill
  close(fds[1]);
  close(exec_fds[1]);
  int exec_errno = 0;
  const ssize_t got = read(exec_fds[0], &exec_errno, sizeof(exec_errno));
  close(exec_fds[0]);
  if (got == sizeof(exec_errno)) {
    close(fds[0]);
    waitpid(pid, nullptr, 0);
    return absl::NotFoundError(absl::StrCat("cannot run \"", options.argv[0],
                                            "\": ", std::strerror(exec_errno),
                                            "; is it installed (deploy/install-deps.sh)?"));
  }

  std::ofstream log;
  if (!options.log_path.empty()) log.open(options.log_path, std::ios::app);
  SubprocessResult result;
  std::deque<std::string> tail;
  std::string partial;
  const auto emit = [&](const std::string& line) {
    if (log.is_open()) log << line << '\n';
    if (options.on_line) options.on_line(line);
    tail.push_back(line);
    if (static_cast<int>(tail.size()) > options.tail_lines) tail.pop_front();
  };
  bool open = true, killing = false;
  std::chrono::steady_clock::time_point kill_at;
  int status = 0;
  bool reaped = false;
  while (true) {
    if (open) {
      pollfd p{fds[0], POLLIN, 0};
      const int ready = poll(&p, 1, 50);
      if (ready > 0) {
        char buf[4096];
        const ssize_t n = read(fds[0], buf, sizeof(buf));
        if (n <= 0) {
          open = false;
        } else {
          partial.append(buf, n);
          size_t pos;
          while ((pos = partial.find_first_of("\r\n")) != std::string::npos) {
            if (pos > 0) emit(partial.substr(0, pos));
            partial.erase(0, pos + 1);
          }
        }
      }
    } else {
      usleep(20000);
    }
    if (!reaped && waitpid(pid, &status, WNOHANG) == pid) reaped = true;
    if (reaped && !open) break;
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (!killing) {
      const bool cancel = options.cancel && options.cancel->IsCancelled();
      const bool timeout = options.timeout_s > 0 && elapsed > options.timeout_s;
      if (cancel || timeout) {
        result.cancelled = cancel;
        result.timed_out = !cancel && timeout;
        killing = true;
        kill(-pid, SIGTERM);
        kill_at = std::chrono::steady_clock::now() +
                  std::chrono::milliseconds(static_cast<int>(options.kill_grace_s * 1000));
      }
    } else if (std::chrono::steady_clock::now() >= kill_at) {
      kill(-pid, SIGKILL);
      kill_at = std::chrono::steady_clock::now() + std::chrono::hours(1);
    }
    // The program may exit while a grandchild still holds the pipe: end the group then.
    if (reaped && open && killing) {
      kill(-pid, SIGKILL);
    }
  }
  close(fds[0]);
  if (!partial.empty()) emit(partial);
  // Whatever the program left running in its group goes with it.
  kill(-pid, SIGKILL);
  if (WIFEXITED(status)) result.exit_code = WEXITSTATUS(status);
  if (WIFSIGNALED(status)) result.term_signal = WTERMSIG(status);
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  result.tail.assign(tail.begin(), tail.end());
  return result;
}

}  // namespace svbrdf::common
