// run_in_child_process: the body runs in another process; its UserError comes back with its
// message, a crash, a CPU-limit overrun or an interruption becomes a UserError that says so, its
// stderr is not efflow's, and it does not outlive a killed parent.
#include "efflow/base/child_process.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include "../support/user_error.h"
#include "efflow/base/error.h"

namespace efflow {
namespace {

ChildProcessOptions options(long cpu_seconds = 10) {
  ChildProcessOptions o;
  o.file = "x.hdf5";
  o.library = "the library";
  o.cpu_seconds = cpu_seconds;
  return o;
}

using test_support::user_error;

TEST(ChildProcess, TheBodyRunsInAnotherProcessAndReturns) {
  const pid_t parent = ::getpid();
  // The body sees another pid; it says so by not throwing.
  run_in_child_process(
      [&] {
        if (::getpid() == parent) throw UserError("ran in the parent");
      },
      options());
}

TEST(ChildProcess, ItsUserErrorComesBackWithTheSameMessage) {
  EXPECT_EQ(user_error([] {
              run_in_child_process([] { throw UserError("'x.hdf5': no group 'data'"); }, options());
            }),
            "'x.hdf5': no group 'data'");
}

TEST(ChildProcess, AnyOtherExceptionIsAnInternalErrorWithItsText) {
  try {
    run_in_child_process([] { throw std::out_of_range("index 7 of 3"); }, options());
    FAIL() << "nothing thrown";
  } catch (const InternalError& error) {
    EXPECT_STREQ(error.what(), "index 7 of 3");
  }
}

TEST(ChildProcess, ACrashIsAUserErrorNamingTheSignal) {
  EXPECT_EQ(
      user_error([] { run_in_child_process([] { std::raise(SIGSEGV); }, options()); }),
      "'x.hdf5': damaged file: the library crashed reading it (SIGSEGV in the child process)");
  EXPECT_EQ(
      user_error([] { run_in_child_process([] { std::abort(); }, options()); }),
      "'x.hdf5': damaged file: the library crashed reading it (SIGABRT in the child process)");
  EXPECT_EQ(
      user_error([] { run_in_child_process([] { ::_exit(1); }, options()); }),
      "'x.hdf5': damaged file: the library crashed reading it (the child process ended with exit "
      "status 1)");
}

TEST(ChildProcess, AnEndlessLoopEndsAtTheCpuLimit) {
  const auto start = std::chrono::steady_clock::now();
  const std::string message = user_error([] {
    run_in_child_process(
        [] {
          volatile unsigned long spin = 0;
          for (;;) spin = spin + 1;
        },
        options(/*cpu_seconds=*/1));
  });
  EXPECT_EQ(message,
            "'x.hdf5': damaged file: the library did not finish reading it within 1 s of CPU "
            "time");
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(30));
}

TEST(ChildProcess, AnInterruptionIsNotCalledACrash) {
  EXPECT_EQ(user_error([] { run_in_child_process([] { std::raise(SIGTERM); }, options()); }),
            "'x.hdf5': reading it was interrupted (SIGTERM)");
}

TEST(ChildProcess, TheChildsStderrIsNotEfflows) {
  testing::internal::CaptureStderr();
  run_in_child_process([] { std::fputs("HDF5-DIAG: noise\n", stderr); }, options());
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
}

TEST(ChildProcess, InProcessReadsRunTheBodyHere) {
  ::setenv("EFFLOW_IN_PROCESS_READS", "1", 1);
  const pid_t parent = ::getpid();
  bool here = false;
  run_in_child_process([&] { here = ::getpid() == parent; }, options());
  ::unsetenv("EFFLOW_IN_PROCESS_READS");
  EXPECT_TRUE(here);
}

TEST(ChildProcess, TheChildDiesWithItsParent) {
  // A process that runs a body which writes its pid and then sleeps; killing that process
  // (as a fuzzer's timeout or an OOM kill would) must take the body's process with it.
  const std::string pid_file =
      (std::filesystem::temp_directory_path() / ("efflow_child_" + std::to_string(::getpid())))
          .string();
  std::filesystem::remove(pid_file);
  const pid_t middle = ::fork();
  ASSERT_GE(middle, 0);
  if (middle == 0) {
    run_in_child_process(
        [&] {
          std::ofstream(pid_file) << ::getpid();
          ::sleep(60);
        },
        options());
    ::_exit(0);
  }
  pid_t grandchild = 0;
  for (int i = 0; i < 500 && grandchild == 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    std::ifstream(pid_file) >> grandchild;
  }
  ASSERT_GT(grandchild, 0) << "the body never ran";
  ::kill(middle, SIGKILL);
  ::waitpid(middle, nullptr, 0);
  bool gone = false;
  for (int i = 0; i < 500 && !gone; ++i) {
    // The grandchild is reparented (to init or a subreaper) and reaped there; a zombie of a
    // subreaper that does not reap still counts as gone (state Z in /proc).
    std::ifstream stat("/proc/" + std::to_string(grandchild) + "/stat");
    std::string pid, name, state;
    gone = !(stat >> pid >> name >> state) || state == "Z";
    if (!gone) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  std::filesystem::remove(pid_file);
  EXPECT_TRUE(gone) << "the body's process " << grandchild << " outlived its parent";
}

}  // namespace
}  // namespace efflow
