#include "run_process.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace clusterbake::testing {
namespace {

void close_fd(int& fd) {
    if (fd >= 0) ::close(fd);
    fd = -1;
}

// Reads what is available on fd into text; false at end of file or on an error.
bool drain(int fd, std::string& text) {
    char buffer[8192];
    for (;;) {
        const ssize_t n = ::read(fd, buffer, sizeof buffer);
        if (n > 0) {
            text.append(buffer, size_t(n));
            return true;
        }
        if (n < 0 && errno == EINTR) continue;
        return false;
    }
}

}  // namespace

ProcessResult run_process(const std::vector<std::string>& argv, std::chrono::milliseconds timeout,
                          const Interrupt& interrupt) {
    ProcessResult result;
    if (argv.empty()) {
        result.err = "run_process: empty argv";
        return result;
    }
    // Everything the child needs is prepared before fork: between fork and exec only
    // async-signal-safe calls are allowed (the test process has other threads, e.g. TBB's).
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);

    // O_CLOEXEC everywhere: no other child started meanwhile inherits our pipe ends (which would
    // keep them open and delay end of file), and the status pipe closes by itself on exec.
    int out_pipe[2] = {-1, -1}, err_pipe[2] = {-1, -1}, status_pipe[2] = {-1, -1};
    const int null_fd = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
    if (null_fd < 0 || ::pipe2(out_pipe, O_CLOEXEC) != 0 || ::pipe2(err_pipe, O_CLOEXEC) != 0 ||
        ::pipe2(status_pipe, O_CLOEXEC) != 0) {
        result.err = std::string("run_process: ") + std::strerror(errno);
        for (int* fd : {&out_pipe[0], &out_pipe[1], &err_pipe[0], &err_pipe[1], &status_pipe[0],
                        &status_pipe[1]})
            close_fd(*fd);
        if (null_fd >= 0) ::close(null_fd);
        return result;
    }

    const pid_t pid = ::fork();
    if (pid == 0) {
        // Its own process group, so a timeout kills whatever the child started as well (a
        // wrapper script's grandchild would otherwise outlive the test, holding the pipes).
        ::setpgid(0, 0);
        // dup2 clears O_CLOEXEC on the copies, so exactly fds 0, 1, 2 survive the exec.
        if (::dup2(null_fd, 0) < 0 || ::dup2(out_pipe[1], 1) < 0 || ::dup2(err_pipe[1], 2) < 0) {
            const int e = errno;
            (void)!::write(status_pipe[1], &e, sizeof e);
            ::_exit(127);
        }
        ::execv(args[0], args.data());
        const int e = errno;
        (void)!::write(status_pipe[1], &e, sizeof e);
        ::_exit(127);
    }
    // Set on both sides, so the group exists before any kill below whichever side runs first.
    if (pid > 0) ::setpgid(pid, pid);
    ::close(null_fd);
    close_fd(out_pipe[1]);
    close_fd(err_pipe[1]);
    close_fd(status_pipe[1]);
    if (pid < 0) {
        result.err = std::string("run_process: fork: ") + std::strerror(errno);
        close_fd(out_pipe[0]);
        close_fd(err_pipe[0]);
        close_fd(status_pipe[0]);
        return result;
    }

    // End of file on the status pipe means exec succeeded; an errno means it did not.
    int exec_errno = 0;
    ssize_t n;
    do {
        n = ::read(status_pipe[0], &exec_errno, sizeof exec_errno);
    } while (n < 0 && errno == EINTR);
    close_fd(status_pipe[0]);
    const bool exec_failed = n == ssize_t(sizeof exec_errno);

    // Both pipes are read together: reading one to its end first would deadlock once the child
    // fills the other pipe's buffer (64 KiB on Linux).
    const auto start = std::chrono::steady_clock::now();
    const auto deadline = start + timeout;
    const bool on_text = !interrupt.err_contains.empty();
    bool interrupt_due = !exec_failed && (on_text || interrupt.after.count() > 0);
    while (out_pipe[0] >= 0 || err_pipe[0] >= 0) {
        const auto now = std::chrono::steady_clock::now();
        const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - now);
        if (left.count() <= 0) {
            ::kill(-pid, SIGKILL);
            result.timed_out = true;
            break;
        }
        long long wait_ms = std::min<long long>(left.count(), 1000);
        if (interrupt_due && on_text) {
            if (result.err.find(interrupt.err_contains) != std::string::npos) {
                ::kill(pid, SIGINT);
                interrupt_due = false;
            }
        } else if (interrupt_due) {
            const auto until = std::chrono::duration_cast<std::chrono::milliseconds>(
                start + interrupt.after - now);
            if (until.count() <= 0) {
                ::kill(pid, SIGINT);
                interrupt_due = false;
            } else {
                wait_ms = std::min<long long>(wait_ms, until.count());
            }
        }
        pollfd fds[2] = {{out_pipe[0], POLLIN, 0}, {err_pipe[0], POLLIN, 0}};
        const int ready = ::poll(fds, 2, int(wait_ms));
        if (ready < 0 && errno != EINTR) {
            ::kill(-pid, SIGKILL);
            result.err += std::string("run_process: poll: ") + std::strerror(errno);
            break;
        }
        if (ready <= 0) continue;
        // poll ignores negative fds, so a closed pipe simply stops reporting.
        if (fds[0].revents != 0 && !drain(out_pipe[0], result.out)) close_fd(out_pipe[0]);
        if (fds[1].revents != 0 && !drain(err_pipe[0], result.err)) close_fd(err_pipe[0]);
    }
    close_fd(out_pipe[0]);
    close_fd(err_pipe[0]);

    int status = 0;
    while (::waitpid(pid, &status, 0) < 0) {
        if (errno != EINTR) {
            result.err += std::string("run_process: waitpid: ") + std::strerror(errno);
            return result;
        }
    }
    if (exec_failed) {
        result.err += "run_process: cannot execute " + argv[0] + ": " + std::strerror(exec_errno);
        result.exit_code = 127;
    } else if (WIFEXITED(status)) {
        result.exit_code = WEXITSTATUS(status);
    } else if (WIFSIGNALED(status)) {
        result.signal = WTERMSIG(status);
        result.exit_code = 128 + result.signal;
    }
    return result;
}

}  // namespace clusterbake::testing
