// README's first command, scripts/main-job.sh, run end to end at a tiny scale (3 demonstrations,
// 20 training steps, 2 evaluation episodes) with the efflow binary of this build: collect,
// train, evaluate with a video. The script's command lines are checked by nothing else, and one
// of them once stopped working unnoticed (collect's --out refused the script's file name).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "efflow_process.h"

namespace efflow {
namespace {

namespace fs = std::filesystem;
using test_process::slurp;

// Runs `bash scripts/main-job.sh` with the tiny scale's environment; stdout and stderr to log.
int run_main_job(const fs::path& work_dir, const fs::path& log) {
  const pid_t pid = fork();
  if (pid == 0) {
    std::FILE* out = std::freopen(log.c_str(), "w", stdout);
    if (out == nullptr || dup2(fileno(stdout), 2) < 0) _exit(126);
    setenv("EFFLOW_BIN", test_process::kEfflow.c_str(), 1);
    setenv("EFFLOW_NUM_THREADS", "1", 1);
    setenv("MAIN_JOB_DIR", work_dir.c_str(), 1);
    setenv("MAIN_JOB_EPISODES", "3", 1);
    setenv("MAIN_JOB_STEPS", "20", 1);
    setenv("MAIN_JOB_EVAL_EPISODES", "2", 1);
    const std::string script = std::string(EFFLOW_SOURCE_DIR) + "/scripts/main-job.sh";
    execlp("bash", "bash", script.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  return test_process::wait_for(pid);
}

// The value after `prefix` on the line that starts with it ("" when there is none), up to the
// first space.
std::string after(const std::string& text, const std::string& prefix) {
  const size_t at = text.find("\n" + prefix);
  if (at == std::string::npos) return "";
  const size_t from = at + 1 + prefix.size();
  return text.substr(from, text.find_first_of(" \n", from) - from);
}

TEST(MainJob, CollectsTrainsAndEvaluatesAtATinyScale) {
  const fs::path work =
      fs::temp_directory_path() / ("efflow_main_job_test_" + std::to_string(::getpid()));
  fs::remove_all(work);
  const fs::path log = work.string() + ".log";
  ASSERT_EQ(run_main_job(work, log), 0) << slurp(log);
  const std::string output = "\n" + slurp(log);

  EXPECT_TRUE(fs::is_regular_file(work / "data/stack_d1.hdf5")) << output;
  // The data file is written whole or not at all: no temporary file is left beside it.
  for (const auto& entry : fs::directory_iterator(work / "data"))
    EXPECT_EQ(entry.path().filename(), "stack_d1.hdf5");

  // The run directory and the video the script names exist, relative to where it ran.
  const fs::path run_dir = work / after(output, "run directory: ");
  const fs::path video = work / after(output, "video: ");
  ASSERT_TRUE(fs::is_directory(run_dir)) << output;
  EXPECT_TRUE(fs::is_regular_file(run_dir / "checkpoints/final.h5"));
  ASSERT_TRUE(fs::is_regular_file(video)) << output;
  EXPECT_GT(fs::file_size(video), 1000u);

  // eval.json: both NFEs, each over the 2 episodes.
  const nlohmann::json eval = nlohmann::json::parse(slurp(run_dir / "eval.json"));
  ASSERT_EQ(eval["results"].size(), 2u) << eval.dump();
  EXPECT_EQ(eval["results"][0]["nfe"], 1);
  EXPECT_EQ(eval["results"][1]["nfe"], 3);
  for (const nlohmann::json& result : eval["results"]) EXPECT_EQ(result["episodes"].size(), 2u);
  fs::remove_all(work);
  fs::remove(log);
}

}  // namespace
}  // namespace efflow
