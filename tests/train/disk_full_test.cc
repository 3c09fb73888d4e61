// A disk that fills while efflow writes: every writer (datasets, checkpoints, configs, metrics,
// bundles) says "No space left on device" in one line naming the file, exits 2, leaves no
// temporary file, and never replaces an existing file with a damaged one. The disk is a small
// tmpfs mounted for the test (root only; skipped where mounting is not allowed).
#include <gtest/gtest.h>
#include <sys/mount.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "efflow_process.h"

namespace efflow {
namespace {

namespace fs = std::filesystem;
using test_process::slurp;
using test_process::spawn;
using test_process::wait_for;

class DiskFullTest : public ::testing::Test {
 protected:
  void SetUp() override {
    work_ = fs::temp_directory_path() / ("efflow_disk_full_" + std::to_string(::getpid()));
    fs::remove_all(work_);
    fs::create_directories(work_ / "disk");
    if (::geteuid() != 0 ||
        ::mount("tmpfs", (work_ / "disk").c_str(), "tmpfs", 0, "size=1m") != 0) {
      GTEST_SKIP() << "cannot mount a tmpfs here (needs root)";
    }
    mounted_ = true;
  }
  void TearDown() override {
    if (mounted_) ::umount((work_ / "disk").c_str());
    fs::remove_all(work_);
  }
  fs::path disk() const { return work_ / "disk"; }
  // Fills the disk up to `leave` free bytes.
  void fill(size_t leave) {
    const fs::space_info space = fs::space(disk());
    std::ofstream filler(disk() / "filler", std::ios::binary);
    const std::string block(4096, 'x');
    for (size_t left = space.available; left > leave + block.size(); left -= block.size()) {
      filler.write(block.data(), static_cast<std::streamsize>(block.size()));
    }
  }
  std::vector<std::string> disk_files() const {
    std::vector<std::string> names;
    for (const auto& e : fs::recursive_directory_iterator(disk())) {
      names.push_back(fs::relative(e.path(), disk()).string());
    }
    std::sort(names.begin(), names.end());
    return names;
  }
  // One line "efflow: error: ... PATH ... No space left on device", exit 2.
  void expect_disk_full(const std::vector<std::string>& args, const std::string& path) {
    const fs::path log = work_ / "log.txt";
    EXPECT_EQ(wait_for(spawn(args, log)), 2) << args[0];
    const std::string text = slurp(log);
    const std::string last = text.substr(
        text.rfind("efflow: error: ") == std::string::npos ? 0 : text.rfind("efflow: error: "));
    EXPECT_NE(last.find(path), std::string::npos) << text;
    EXPECT_NE(last.find("No space left on device"), std::string::npos) << text;
    EXPECT_EQ(std::count(last.begin(), last.end(), '\n'), 1) << text;
  }

  fs::path work_;
  bool mounted_ = false;
};

TEST_F(DiskFullTest, CollectKeepsTheOldDatasetAndNamesTheFullDisk) {
  const fs::path data = disk() / "lift.hdf5";
  { std::ofstream(data, std::ios::binary) << "the old dataset"; }
  fill(16 << 10);
  expect_disk_full(
      {"collect", "--task", "lift", "--variant", "D0", "--episodes", "2", "--out", data.string()},
      data.string());
  EXPECT_EQ(slurp(data), "the old dataset");
  EXPECT_EQ(disk_files(), (std::vector<std::string>{"filler", "lift.hdf5"}));
}

TEST_F(DiskFullTest, TrainingAndExportNameTheFileThatDidNotFit) {
  // A dataset and a run written while there is room; then the disk fills.
  const fs::path data = work_ / "lift.hdf5";
  ASSERT_EQ(wait_for(spawn({"collect", "--task", "lift", "--variant", "D0", "--episodes", "2",
                            "--out", data.string()},
                           work_ / "collect.log")),
            0);
  const std::string config =
      std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/bullet_state.yaml";
  const std::vector<std::string> train = {"train",
                                          config,
                                          "task=lift_d0",
                                          "policy=nonequi",
                                          "data.path=" + data.string(),
                                          "train.steps=2",
                                          "train.warmup_steps=1",
                                          "eval.every=0",
                                          "eval.episodes=1",
                                          "eval.max_steps=2"};
  const fs::path run = disk() / "run";
  fill(24 << 10);  // room for config.yaml and metrics, not for a checkpoint
  std::vector<std::string> args = train;
  args.insert(args.end(), {"--out", run.string()});
  expect_disk_full(args, (run / "checkpoints").string());
  // It failed before its first checkpoint: the run directory it made is gone.
  EXPECT_FALSE(fs::exists(run));
  EXPECT_EQ(disk_files(), std::vector<std::string>{"filler"});

  fs::remove(disk() / "filler");
  const fs::path good = work_ / "run";
  args = train;
  args.insert(args.end(), {"--out", good.string()});
  ASSERT_EQ(wait_for(spawn(args, work_ / "train.log")), 0) << slurp(work_ / "train.log");
  const fs::path bundle = disk() / "policy.efpb";
  { std::ofstream(bundle, std::ios::binary) << "the old bundle"; }
  fill(8 << 10);
  expect_disk_full({"export", good.string(), "--out", bundle.string()}, bundle.string());
  EXPECT_EQ(slurp(bundle), "the old bundle");
  EXPECT_EQ(disk_files(), (std::vector<std::string>{"filler", "policy.efpb"}));
}

// A folder the machine will not write (a read-only mount, which root cannot write either):
// resuming and evaluating a run there are one line naming the file, exit 2, never "internal
// error".
TEST_F(DiskFullTest, AReadOnlyRunFolderIsOneLineNamingTheFile) {
  const std::string toy = std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/toy_cfm.yaml";
  const fs::path run = disk() / "run";
  const fs::path log = work_ / "log.txt";
  // Room for the run's checkpoints first (the fixture's disk is small to fill fast).
  ASSERT_EQ(::mount(nullptr, disk().c_str(), nullptr, MS_REMOUNT, "size=64m"), 0);
  ASSERT_EQ(wait_for(spawn({"train", toy, "train.steps=20", "train.checkpoint_every=10",
                            "eval.samples=200", "--out", run.string()},
                           log)),
            0)
      << slurp(log);
  ASSERT_EQ(::mount(nullptr, disk().c_str(), nullptr, MS_REMOUNT | MS_RDONLY, nullptr), 0);
  const auto expect_refused = [&](const std::vector<std::string>& args, const fs::path& file) {
    EXPECT_EQ(wait_for(spawn(args, log)), 2) << args[0];
    const std::string text = slurp(log);
    EXPECT_EQ(text.rfind("efflow: error: ", 0), 0u) << text;
    EXPECT_NE(text.find(file.string()), std::string::npos) << text;
    EXPECT_NE(text.find("Read-only file system"), std::string::npos) << text;
    EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 1) << text;
  };
  expect_refused({"train", (run / "config.yaml").string(), "--resume", run.string()},
                 run / "metrics.jsonl");
  // The evaluation's own record under evals/ comes first (eval.json is a copy of it).
  expect_refused({"eval", run.string()}, run / "evals");
}

}  // namespace
}  // namespace efflow
