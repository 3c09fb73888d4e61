// `efflow collect`, `replay` and `render` run as real processes on hostile input: bad options,
// damaged datasets, output paths in folders that do not exist, and a collection interrupted by
// SIGINT or SIGKILL. Each bad input is one line on stderr naming the file or option, exit code
// 2, and nothing from HDF5, OpenCV or glog; an existing --out file is never touched by a
// collect that does not complete.
#include <H5Cpp.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <thread>

#include "tests/train/efflow_process.h"

namespace efflow {
namespace {

namespace fs = std::filesystem;
using test_process::slurp;
using test_process::spawn;
using test_process::wait_for;

class DataCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string test = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    dir_ = fs::temp_directory_path() / ("efflow_data_cli_" + test + "_" + std::to_string(getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "out");
    log_ = dir_ / "efflow.log";
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Runs efflow to the end; its exit code (minus the signal that ended it).
  int run(const std::vector<std::string>& args) { return wait_for(spawn(args, log_)); }
  std::string log() const { return slurp(log_); }

  // Expects `args` to fail with exit code 2 and exactly the line "efflow: error: <message>".
  void expect_refused(const std::vector<std::string>& args, const std::string& message) {
    EXPECT_EQ(run(args), 2) << log();
    EXPECT_EQ(log(), "efflow: error: " + message + "\n");
  }

  // A dataset replay can open (env_name lift, 3 steps of a 33-D state and 7-D actions), damaged
  // by `damage` before it is closed.
  std::string write_dataset(const std::function<void(H5::H5File&)>& damage) {
    const std::string path = (dir_ / "demos.hdf5").string();
    H5::H5File file(path, H5F_ACC_TRUNC);
    H5::Group data = file.createGroup("data");
    H5::StrType text(H5::PredType::C_S1, H5T_VARIABLE);
    data.createAttribute("env_args", text, H5::DataSpace(H5S_SCALAR))
        .write(text, std::string(R"({"env_name": "lift"})"));
    H5::Group demo = data.createGroup("demo_0");
    for (auto [name, cols] : {std::pair<const char*, hsize_t>{"states", 33}, {"actions", 7}}) {
      const hsize_t dims[2] = {3, cols};
      std::vector<double> values(3 * cols, 0.0);
      if (std::string(name) == "actions") values[1 * cols + 4] = std::nan("");
      demo.createDataSet(name, H5::PredType::IEEE_F64LE, H5::DataSpace(2, dims))
          .write(values.data(), H5::PredType::NATIVE_DOUBLE);
    }
    if (damage) damage(file);
    return path;
  }

  fs::path dir_, log_;
};

TEST_F(DataCliTest, ReplayOfADamagedDatasetIsOneLineNamingTheObject) {
  // A dangling soft link among the demos: listing them touches it, also for --demo 0.
  std::string file =
      write_dataset([](H5::H5File& f) { f.link(H5L_TYPE_SOFT, "/nowhere", "/data/demo_1"); });
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"replay", file}, {"replay", file, "--demo", "0"}})
    expect_refused(args, "'" + file + "': data/demo_1 is a soft link to '/nowhere', which does " +
                             "not exist");
  file = write_dataset([&](H5::H5File& f) {
    H5Lcreate_external((dir_ / "missing.hdf5").c_str(), "/data/demo_0", f.getId(), "data/demo_1",
                       H5P_DEFAULT, H5P_DEFAULT);
  });
  expect_refused({"replay", file, "--demo", "0"},
                 "'" + file + "': data/demo_1 is an external link to '/data/demo_0' in file '" +
                     (dir_ / "missing.hdf5").string() +
                     "', which cannot be opened (a missing file or object)");
  file = write_dataset([](H5::H5File& f) {
    f.unlink("data/demo_0/actions");
    f.createGroup("data/demo_0/actions");
  });
  expect_refused({"replay", file},
                 "'" + file + "': data/demo_0/actions is a group, expected a " + "dataset");
  {
    H5::H5File f(file, H5F_ACC_TRUNC);
    const hsize_t dims[1] = {3};
    f.createDataSet("data", H5::PredType::IEEE_F64LE, H5::DataSpace(1, dims));
  }
  expect_refused({"replay", file, "--demo", "0"},
                 "'" + file + "': data is a dataset, expected a group");
}

TEST_F(DataCliTest, ReplayOfANanActionNamesTheDemoAndStepBeforeTheSimulatorSeesIt) {
  const std::string file = write_dataset({});
  expect_refused({"replay", file},
                 "'" + file + "': dataset 'data/demo_0/actions' holds a non-finite value (nan) " +
                     "at step 1 (value 4 of the row)");
}

TEST_F(DataCliTest, ReplayAndRenderCheckTheirOptionsFirst) {
  const std::string file = write_dataset({});
  expect_refused({"replay", file, "--demo", "-1"},
                 "--demo -1: demo numbers start at 0 (leave --demo out to replay all demos)");
  const std::string missing = (dir_ / "no_such_folder").string();
  // Before OpenCV (and GStreamer) get to print warnings of their own.
  expect_refused({"replay", file, "--video", missing + "/v.mp4"},
                 "--video '" + missing + "/v.mp4': folder '" + missing + "' does not exist");
  expect_refused(
      {"replay", file, "--video", dir_.string()},
      "--video '" + dir_.string() + "' is a folder; expected a file name ending in .mp4");
  expect_refused({"render", "--task", "lift", "--out", missing + "/frame.png"},
                 "--out '" + missing + "/frame.png': folder '" + missing + "' does not exist");
  // Sizes and counts are checked alike while the command line is parsed (apps/command.h).
  expect_refused({"replay", file, "--video-size", "0"},
                 "--video-size: expected an integer in [1, 4096], got '0' (see efflow --help)");
  expect_refused({"render", "--task", "lift", "--size", "100000", "--out", missing + "/f.png"},
                 "--size: expected an integer in [1, 4096], got '100000' (see efflow --help)");
  expect_refused(
      {"render", "--task", "lift", "--expert-steps", "-1", "--out", missing + "/f.png"},
      "--expert-steps: expected an integer in [0, 1000000], got '-1' (see efflow --help)");
  EXPECT_FALSE(fs::exists(missing));
}

// --- collect ------------------------------------------------------------------------------

std::vector<std::string> files_in(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir))
    names.push_back(entry.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

TEST_F(DataCliTest, CollectWithABadOptionLeavesAnExistingFileAsItWas) {
  const fs::path out = dir_ / "out/demos.hdf5";
  { std::ofstream(out, std::ios::binary) << "demos collected last week"; }
  expect_refused({"collect", "--task", "lift", "--episodes", "-5", "--out", out.string()},
                 "--episodes: expected an integer in [1, 100000], got '-5' (see efflow --help)");
  expect_refused({"collect", "--task", "lift", "--workers", "0", "--out", out.string()},
                 "--workers: expected an integer in [1, 1024], got '0' (see efflow --help)");
  expect_refused(
      {"collect", "--task", "lift", "--out", (dir_ / "out").string()},
      "--out '" + (dir_ / "out").string() + "' is a folder; expected a file name ending in .hdf5");
  EXPECT_EQ(slurp(out), "demos collected last week");
  EXPECT_EQ(files_in(dir_ / "out"), std::vector<std::string>{"demos.hdf5"});
}

// --task-option KEY=VALUE sets a parameter of the task plugin: a bad key, value or form is one
// line naming the option, and the dataset records the value it was collected with.
TEST_F(DataCliTest, CollectTaskOptionsAreCheckedAndRecorded) {
  const fs::path out = dir_ / "out/demos.hdf5";
  auto collect = [&](const std::string& option) {
    return std::vector<std::string>{"collect", "--task",     "lift",      "--variant",
                                    "D0",      "--episodes", "1",         "--task-option",
                                    option,    "--out",      out.string()};
  };
  expect_refused(collect("expert_modes=sngle"),
                 "--task-option 'expert_modes=sngle': expert_modes: expected one of 'both', "
                 "'single', got 'sngle'");
  expect_refused(collect("nosuch=1"),
                 "--task-option 'nosuch=1': nosuch: unknown key (expected one of: "
                 "expert_modes, type)");
  for (const std::string bad : {"expert_modes", "variant=D1", "data.path=x"}) {
    expect_refused(collect(bad), "--task-option '" + bad +
                                     "': expected KEY=VALUE for a parameter of the task plugin, "
                                     "e.g. expert_modes=single (the task and variant are --task "
                                     "and --variant)");
  }
  EXPECT_FALSE(fs::exists(out));
  ASSERT_EQ(run(collect("expert_modes=single")), 0) << log();
  H5::H5File file(out.string(), H5F_ACC_RDONLY);
  std::string env_args;
  const H5::Attribute attribute = file.openGroup("data").openAttribute("env_args");
  attribute.read(attribute.getStrType(), env_args);
  EXPECT_NE(env_args.find("\"expert_modes\":\"single\""), std::string::npos) << env_args;
}

// Starts a collect far too long to finish into an existing --out, sends `signal` once it has
// kept demos (they are in memory until the end), and returns its exit status.
int interrupted_collect(const fs::path& out, const fs::path& log, int signal) {
  fs::remove(log);  // the previous run's " kept" must not count
  const pid_t pid =
      spawn({"collect", "--task", "lift", "--episodes", "1000", "--out", out.string()}, log);
  const auto start = std::chrono::steady_clock::now();
  while (slurp(log).find(" kept") == std::string::npos &&
         std::chrono::steady_clock::now() - start < std::chrono::seconds(60)) {
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid) {
      ADD_FAILURE() << "collect ended before it kept a demo: " << slurp(log);
      return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_NE(slurp(log).find(" kept"), std::string::npos) << slurp(log);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ::kill(pid, signal);
  return wait_for(pid);
}

TEST_F(DataCliTest, AnInterruptedCollectLeavesAnExistingFileByteIdentical) {
  const fs::path out = dir_ / "out/demos.hdf5";
  { std::ofstream(out, std::ios::binary) << "demos collected last week"; }
  // Appending (rather than chaining operator+) avoids a GCC 12 -Wrestrict false positive.
  std::string not_written = "'";
  not_written.append(out.string()).append("' was not written");
  // Ctrl-C (SIGINT) and kill (SIGTERM): a clean stop, nothing written.
  for (int signal : {SIGINT, SIGTERM}) {
    EXPECT_EQ(interrupted_collect(out, log_, signal), 130) << log();
    EXPECT_NE(log().find(not_written), std::string::npos) << log();
    EXPECT_EQ(slurp(out), "demos collected last week");
    EXPECT_EQ(files_in(dir_ / "out"), std::vector<std::string>{"demos.hdf5"});
  }
  // SIGKILL cannot be caught: --out is still untouched, and nothing else is left either (the
  // demos were in memory).
  EXPECT_EQ(interrupted_collect(out, log_, SIGKILL), -SIGKILL) << log();
  EXPECT_EQ(slurp(out), "demos collected last week");
  EXPECT_EQ(files_in(dir_ / "out"), std::vector<std::string>{"demos.hdf5"});
}

// Ctrl-C (or kill) during `replay --video` stops it at the next step: exit 130, a line saying
// the video was not written, and neither the video nor its temporary left behind.
TEST_F(DataCliTest, AnInterruptedReplayLeavesNoVideoNorTemporary) {
  const fs::path data = dir_ / "demos.hdf5", videos = dir_ / "out";
  ASSERT_EQ(run({"collect", "--task", "lift", "--variant", "D0", "--episodes", "1", "--out",
                 data.string()}),
            0)
      << log();
  for (int signal : {SIGINT, SIGTERM}) {
    SCOPED_TRACE(signal);
    const pid_t pid = spawn({"replay", data.string(), "--video", (videos / "replay.mp4").string(),
                             "--video-size", "256"},
                            log_);
    const auto start = std::chrono::steady_clock::now();
    bool writing = false;
    while (!writing && std::chrono::steady_clock::now() - start < std::chrono::seconds(60)) {
      for (const std::string& name : files_in(videos)) {
        writing = writing || name.find(".tmp-") != std::string::npos;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    EXPECT_TRUE(writing) << log();
    ::kill(pid, signal);
    EXPECT_EQ(wait_for(pid), 130) << log();
    EXPECT_NE(log().find("stopped by a signal; '" + (videos / "replay.mp4").string() +
                         "' was not written"),
              std::string::npos)
        << log();
    EXPECT_EQ(files_in(videos), std::vector<std::string>{});
  }
}

}  // namespace
}  // namespace efflow
