// write_file_atomically under a signal: SIGINT or SIGTERM arriving while the temporary is being
// written waits until it has been renamed over the target, then goes to the handler that was
// there before (the default one ends the process, a stop handler sees it), so that Ctrl-C
// never leaves a .<name>.tmp.<pid> behind, nor a half-written target.
#include "efflow/base/atomic_file.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

namespace efflow {
namespace {

namespace fs = std::filesystem;

volatile std::sig_atomic_t g_stopped = 0;

std::vector<std::string> files_in(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename());
  return names;
}

// Forks a child that writes `bytes` bytes to DIR/eval.json (with a stop handler installed when
// `handled`), sends it `signal` once its temporary exists, and returns its wait status.
int signalled_write(const fs::path& dir, size_t bytes, int signal, bool handled) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    if (handled) {
      struct sigaction stop = {};
      stop.sa_handler = [](int) { g_stopped = 1; };
      sigemptyset(&stop.sa_mask);
      ::sigaction(signal, &stop, nullptr);
    } else {
      std::signal(signal, SIG_DFL);
    }
    try {
      write_file_atomically((dir / "eval.json").string(), std::string(bytes, 'x'));
    } catch (...) {
      std::_Exit(3);
    }
    std::_Exit(g_stopped ? 130 : 0);
  }
  const fs::path tmp = dir / (".eval.json.tmp." + std::to_string(pid));
  const auto start = std::chrono::steady_clock::now();
  while (!fs::exists(tmp) && std::chrono::steady_clock::now() - start < std::chrono::seconds(30)) {
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  EXPECT_TRUE(fs::exists(tmp)) << "the child never started its write";
  ::kill(pid, signal);
  int status = 0;
  ::waitpid(pid, &status, 0);
  return status;
}

TEST(AtomicFileTest, ASignalDuringTheWriteIsDeliveredAfterTheRename) {
  const fs::path dir =
      fs::temp_directory_path() / ("efflow_atomic_file_test_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const size_t bytes = size_t{96} << 20;  // long enough to be interrupted while it is written
  for (int signal : {SIGINT, SIGTERM}) {
    SCOPED_TRACE(signal);
    // The default action: the process ends by the signal, after the file is whole.
    fs::remove(dir / "eval.json");
    const int status = signalled_write(dir, bytes, signal, /*handled=*/false);
    EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == signal) << status;
    EXPECT_EQ(files_in(dir), std::vector<std::string>{"eval.json"});
    EXPECT_EQ(fs::file_size(dir / "eval.json"), bytes);
    // A stop handler (efflow's Ctrl-C): it sees the signal once the write returns.
    fs::remove(dir / "eval.json");
    const int handled = signalled_write(dir, bytes, signal, /*handled=*/true);
    EXPECT_TRUE(WIFEXITED(handled) && WEXITSTATUS(handled) == 130) << handled;
    EXPECT_EQ(files_in(dir), std::vector<std::string>{"eval.json"});
    EXPECT_EQ(fs::file_size(dir / "eval.json"), bytes);
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace efflow
