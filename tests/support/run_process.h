// Runs a program as a child process for tests of command-line tools: argv is passed to execv
// directly (no shell, so arguments with spaces or quotes arrive unchanged), stdin is /dev/null,
// stdout and stderr are captured separately, and a timeout kills a child that hangs.
#pragma once

#include <chrono>
#include <string>
#include <vector>

namespace clusterbake::testing {

struct ProcessResult {
    // The child's exit status; 128 + N when it died from signal N (as a shell reports it);
    // 127 when argv[0] could not be executed (the reason is then in err); -1 when no child could
    // be started at all.
    int exit_code = -1;
    bool timed_out = false;  // killed with SIGKILL after the timeout (exit_code is then 128 + 9)
    int signal = 0;          // the signal the child died from; 0 when it exited by itself
    std::string out;         // everything the child wrote to stdout
    std::string err;         // everything the child wrote to stderr
};

// When to send the child SIGINT (a Ctrl-C test): once its stderr contains `err_contains` (a
// progress line that shows the work running, so the signal lands in it however fast or slow
// the machine), or else `after` its start. Neither set: never.
struct Interrupt {
    std::string err_contains;
    std::chrono::milliseconds after{0};
};

// argv[0] is the program's path (not searched in PATH). Blocks until the child exits or the
// timeout passes; in the latter case the child and everything it started (it runs in its own
// process group) are killed, and the child is reaped before returning.
ProcessResult run_process(const std::vector<std::string>& argv,
                          std::chrono::milliseconds timeout = std::chrono::seconds(60),
                          const Interrupt& interrupt = {});

}  // namespace clusterbake::testing
