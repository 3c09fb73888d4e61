#include "efflow/base/child_process.h"

#include <fcntl.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "efflow/base/error.h"

// Present only in sanitizer builds. libFuzzer registers a death callback that writes a crash
// artifact for the input being fuzzed; a child that dies must not run it (the input is refused
// with a UserError in the parent, which is what efflow promises).
extern "C" __attribute__((weak)) void __sanitizer_set_death_callback(void (*callback)(void));

namespace efflow {
namespace {

constexpr int kExitUserError = 2;
constexpr int kExitOtherError = 3;

std::string signal_name(int signal) {
  switch (signal) {
    case SIGSEGV:
      return "SIGSEGV";
    case SIGBUS:
      return "SIGBUS";
    case SIGABRT:
      return "SIGABRT";
    case SIGFPE:
      return "SIGFPE";
    case SIGILL:
      return "SIGILL";
    case SIGKILL:
      return "SIGKILL";
    case SIGXCPU:
      return "SIGXCPU";
    case SIGTERM:
      return "SIGTERM";
    case SIGINT:
      return "SIGINT";
    case SIGHUP:
      return "SIGHUP";
    default:
      return "signal " + std::to_string(signal);
  }
}

void write_all(int fd, const std::string& text) {
  size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return;
    done += static_cast<size_t>(n);
  }
}

std::string read_all(int fd) {
  std::string text;
  char buffer[4096];
  for (;;) {
    const ssize_t n = ::read(fd, buffer, sizeof buffer);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return text;
    text.append(buffer, static_cast<size_t>(n));
  }
}

// The child: quiet, bounded, and gone with its parent; then `body`, reported through `fd`.
[[noreturn]] void run_child(const std::function<void()>& body, long cpu_seconds, pid_t parent,
                            int fd) {
  ::prctl(PR_SET_PDEATHSIG, SIGKILL);
  if (::getppid() != parent) ::_exit(kExitOtherError);  // the parent died before prctl
  if (__sanitizer_set_death_callback) __sanitizer_set_death_callback(nullptr);
  // Crashes end the child at once (no handler of the parent's, no core file).
  for (int crash : {SIGSEGV, SIGBUS, SIGABRT, SIGFPE, SIGILL, SIGXCPU}) std::signal(crash, SIG_DFL);
  const rlimit no_core{0, 0};
  ::setrlimit(RLIMIT_CORE, &no_core);
  const rlim_t cpu = static_cast<rlim_t>(cpu_seconds);
  const rlimit cpu_limit{cpu, cpu + 1};  // SIGXCPU at the soft limit, SIGKILL a second later
  ::setrlimit(RLIMIT_CPU, &cpu_limit);
  const int null = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
  if (null >= 0) {
    ::dup2(null, STDOUT_FILENO);
    ::dup2(null, STDERR_FILENO);
  }
  int status = 0;
  try {
    body();
  } catch (const UserError& error) {
    write_all(fd, error.what());
    status = kExitUserError;
  } catch (...) {
    write_all(fd, current_exception_text());
    status = kExitOtherError;
  }
  ::_exit(status);
}

}  // namespace

ChildProcessOptions reading_options(const std::string& file) {
  std::error_code no_size;
  const auto bytes = std::filesystem::file_size(file, no_size);
  ChildProcessOptions options;
  options.file = file;
  // Measured: efflow's stack D1 image dataset (19 MiB, deflate, 448 MiB of images) takes about 2 s
  // to open, its whole content read (benchmarks/dataset_open_bench), 0.1 s per MiB; 5 s per MiB
  // leaves room for data that compresses far better.
  options.cpu_seconds = 2 + (no_size ? 0 : 5 * static_cast<long>(bytes >> 20));
  return options;
}

void run_in_child_process(const std::function<void()>& body, const ChildProcessOptions& options) {
  const char* in_process = std::getenv("EFFLOW_IN_PROCESS_READS");
  if (in_process && std::strcmp(in_process, "1") == 0) return body();
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) return body();
  const pid_t parent = ::getpid();
  const pid_t child = ::fork();
  if (child < 0) {  // no process to spare: read here, unprotected, rather than not at all
    ::close(fds[0]);
    ::close(fds[1]);
    return body();
  }
  if (child == 0) {
    ::close(fds[0]);
    run_child(body, options.cpu_seconds, parent, fds[1]);
  }
  ::close(fds[1]);
  const std::string message = read_all(fds[0]);
  ::close(fds[0]);
  int status = 0;
  while (::waitpid(child, &status, 0) < 0) {
    if (errno != EINTR) throw InternalError("waitpid failed: " + std::string(std::strerror(errno)));
  }
  const std::string subject = "'" + options.file + "': ";
  const std::string crashed = subject + "damaged file: " + options.library + " crashed reading it";
  const std::string cpu = std::to_string(options.cpu_seconds) + " s of CPU time";
  if (WIFEXITED(status)) {
    switch (WEXITSTATUS(status)) {
      case 0:
        return;
      case kExitUserError:
        throw UserError(message);
      case kExitOtherError:
        throw InternalError(message);
      default:  // a sanitizer's report ends the child with its exit code
        throw UserError(crashed + " (the child process ended with exit status " +
                        std::to_string(WEXITSTATUS(status)) + ")");
    }
  }
  const int signal = WIFSIGNALED(status) ? WTERMSIG(status) : 0;
  if (signal == SIGINT || signal == SIGTERM || signal == SIGHUP)
    throw UserError(subject + "reading it was interrupted (" + signal_name(signal) + ")");
  if (signal == SIGXCPU)
    throw UserError(subject + "damaged file: " + options.library +
                    " did not finish reading it within " + cpu);
  if (signal == SIGKILL)
    throw UserError(subject + "reading it was killed (SIGKILL: out of memory, or past " + cpu +
                    ")");
  throw UserError(crashed + " (" + signal_name(signal) + " in the child process)");
}

}  // namespace efflow
