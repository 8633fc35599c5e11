// Runs an external program (COLMAP) as a child process group: streams its output line by line,
// enforces a timeout, and on cancel or timeout ends the whole group (SIGTERM, then SIGKILL after
// a grace period) so that no helper process outlives the job. If the calling process is killed
// outright (SIGKILL), the kernel kills the child too (PR_SET_PDEATHSIG; the child's own children
// are not covered).
#pragma once

#include <csignal>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/progress/progress.h"

namespace svbrdf::common {

struct SubprocessOptions {
  std::vector<std::string> argv;  // argv[0] is looked up on PATH
  std::string working_dir;        // empty: inherit
  // "NAME=value" entries set in the child's environment on top of this process's (same NAME:
  // this one wins).
  std::vector<std::string> env;
  double timeout_s = 0;     // wall-clock limit in seconds; 0 = none
  double kill_grace_s = 2;  // SIGTERM -> SIGKILL delay, seconds
  std::string log_path;     // if set, stdout+stderr are appended to this file
  std::function<void(const std::string& line)> on_line;  // each output line (stdout+stderr)
  const CancelToken* cancel = nullptr;                   // polled every 50 ms
  int tail_lines = 30;  // how many last lines to keep in the result
};

struct SubprocessResult {
  int exit_code = -1;   // when the program exited by itself
  int term_signal = 0;  // when a signal ended it
  bool timed_out = false;
  bool cancelled = false;
  double seconds = 0;
  std::vector<std::string> tail;  // last output lines, for error messages
  bool Succeeded() const { return exit_code == 0 && !timed_out && !cancelled && term_signal == 0; }
  // Ended by SIGKILL from outside (the kernel's out-of-memory killer, an operator), not by our
  // timeout or cancel: a machine fault that another attempt may not meet.
  bool KilledFromOutside() const { return term_signal == SIGKILL && !timed_out && !cancelled; }
  std::string TailText() const;  // the tail joined by newlines
};

// For programs that log with glog (COLMAP): to stderr, which RunSubprocess captures, instead of
// a file per run in $TMPDIR that nobody removes.
inline const std::vector<std::string> kGlogToStderrEnv = {"GLOG_logtostderr=1"};

// Whether `program` can be run: a path with a '/' that is executable, or a name found executable
// in a directory of PATH (as execvp would look it up).
bool CanExecute(const std::string& program);

// Fails only when the program cannot be started (not found, fork failure); a non-zero exit,
// a timeout or a cancel are reported in the result.
absl::StatusOr<SubprocessResult> RunSubprocess(const SubprocessOptions& options);

}  // namespace svbrdf::common
