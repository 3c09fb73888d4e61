// `efflow train` and `efflow eval` run as real processes.
// Exact resume: a training process is killed with SIGKILL at a random moment, then
// `efflow train --resume RUN_DIR` finishes it; the final checkpoint must equal, bit for bit, that
// of an uninterrupted run of the same config. A changed config is refused, naming the key.
// Bad input (a dataset without a configured key, a checkpoint from another config, a run
// directory that cannot be written, a diverging run): one line naming the path, exit code 2,
// nothing left behind but a checkpoint that holds work.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <opencv2/videoio.hpp>
#include <random>
#include <sstream>
#include <thread>

#include "efflow/data/checkpoint_file.h"
#include "efflow/tensor/tensor.h"
#include "efflow_process.h"

namespace efflow {
namespace {

namespace fs = std::filesystem;
using test_process::slurp;
using test_process::spawn;
using test_process::wait_for;

const std::string kConfig = std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/toy_fabo.yaml";
const std::vector<std::string> kOverrides = {"train.steps=400", "train.checkpoint_every=25",
                                             "train.log_every=25", "train.batch_size=64"};

fs::path scratch(const std::string& name) {
  fs::path dir =
      fs::temp_directory_path() / ("efflow_resume_test_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(dir);
  return dir;
}

std::vector<std::string> train_args(const fs::path& out,
                                    const std::vector<std::string>& extra = {}) {
  std::vector<std::string> args = {"train", kConfig};
  args.insert(args.end(), kOverrides.begin(), kOverrides.end());
  args.insert(args.end(), extra.begin(), extra.end());
  args.push_back("--out");
  args.push_back(out.string());
  return args;
}

// Every tensor and attribute of two checkpoints, compared bit for bit.
void expect_identical(const std::string& a_file, const std::string& b_file) {
  const nn::Archive a = nn::load_archive(a_file), b = nn::load_archive(b_file);
  for (const char* group_name : {"model/params", "model/buffers", "ema/params", "ema/buffers"}) {
    const std::string group = group_name;
    const std::vector<std::string> names = a.names_in(group);
    ASSERT_EQ(names, b.names_in(group)) << group;
    ASSERT_FALSE(names.empty()) << group;
    for (const std::string& name : names) {
      const Tensor& x = a.get(group + "/" + name);
      const Tensor& y = b.get(group + "/" + name);
      ASSERT_EQ(x.shape(), y.shape()) << name;
      ASSERT_EQ(std::memcmp(x.data<float>(), y.data<float>(), x.numel() * sizeof(float)), 0)
          << group << "/" << name << " differs";
    }
  }
  for (const char* key : {"step", "window"}) EXPECT_EQ(a.int_attribute(key), b.int_attribute(key));
  EXPECT_EQ(a.string_attribute("rng"), b.string_attribute("rng"));
  EXPECT_EQ(a.int_attribute("ema/optimization_step"), b.int_attribute("ema/optimization_step"));
}

TEST(Resume, SigkillAtARandomStepThenResumeGivesBitIdenticalWeights) {
  const fs::path reference = scratch("reference"), killed = scratch("killed");
  ASSERT_EQ(wait_for(spawn(train_args(reference), scratch("reference.log"))), 0);

  // Kill after a random delay within the run (it takes about 2-4 s on one thread), once a
  // checkpoint exists so that the resume has something to continue from.
  std::mt19937 gen(static_cast<unsigned>(std::random_device{}()));
  const fs::path log = scratch("killed.log");
  const pid_t pid = spawn(train_args(killed), log);
  const auto start = std::chrono::steady_clock::now();
  while (!fs::exists(killed / "checkpoints/latest.h5") &&
         std::chrono::steady_clock::now() - start < std::chrono::seconds(60)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  std::this_thread::sleep_for(
      std::chrono::milliseconds(std::uniform_int_distribution<>(0, 800)(gen)));
  ::kill(pid, SIGKILL);
  const int status = wait_for(pid);
  ASSERT_TRUE(status == -SIGKILL || status == 0) << status;
  if (status == -SIGKILL) {
    EXPECT_FALSE(fs::exists(killed / "checkpoints/final.h5"));
  }

  ASSERT_EQ(wait_for(spawn({"train", "--resume", killed.string()}, scratch("resumed.log"))), 0)
      << std::ifstream(scratch("resumed.log")).rdbuf();
  expect_identical(reference / "checkpoints/final.h5", killed / "checkpoints/final.h5");
  // metrics.jsonl holds each logged step once, as the uninterrupted run's.
  auto lines = [](const fs::path& f) {
    std::ifstream in(f);
    int n = 0;
    for (std::string line; std::getline(in, line);) ++n;
    return n;
  };
  EXPECT_EQ(lines(killed / "metrics.jsonl"), lines(reference / "metrics.jsonl"));
  fs::remove_all(reference);
  fs::remove_all(killed);
}

// With the batch in two data-parallel shards (their noise forks from the checkpointed generator)
// and a loss that changes with the step.
TEST(Resume, CtrlCStopsWithACheckpointAndTheResumeIsBitIdentical) {
  const fs::path reference = scratch("ctrl_c_reference"), stopped = scratch("ctrl_c");
  // FABO's lambda schedule reads the step: it must be restored exactly and seen alike by both.
  const std::vector<std::string> shards = {"train.data_parallel=2",
                                           "policy.objective.lambda_warmup_steps=100",
                                           "policy.objective.lambda_ramp_steps=200"};
  ASSERT_EQ(wait_for(spawn(train_args(reference, shards), scratch("ctrl_c_reference.log"))), 0);
  const fs::path log = scratch("ctrl_c.log");
  const pid_t pid = spawn(train_args(stopped, shards), log);
  const auto start = std::chrono::steady_clock::now();
  while (!fs::exists(stopped / "checkpoints/latest.h5") &&
         std::chrono::steady_clock::now() - start < std::chrono::seconds(60)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ::kill(pid, SIGINT);
  const int status = wait_for(pid);
  if (status == 0) GTEST_SKIP() << "the run finished before the signal";
  ASSERT_EQ(status, 130) << slurp(log);
  EXPECT_NE(slurp(log).find("continue with: efflow train --resume"), std::string::npos)
      << slurp(log);
  EXPECT_FALSE(fs::exists(stopped / "checkpoints/final.h5"));
  ASSERT_EQ(wait_for(spawn({"train", "--resume", stopped.string()}, scratch("ctrl_c2.log"))), 0);
  expect_identical(reference / "checkpoints/final.h5", stopped / "checkpoints/final.h5");
  fs::remove_all(reference);
  fs::remove_all(stopped);
}

TEST(Resume, RefusesAChangedConfigNamingTheKey) {
  const fs::path run = scratch("changed");
  std::vector<std::string> args = train_args(run);
  args[2] = "train.steps=30";
  ASSERT_EQ(wait_for(spawn(args, scratch("changed.log"))), 0);
  std::vector<std::string> resume = {"train", kConfig, "train.steps=31", "--resume", run.string()};
  const fs::path log = scratch("changed_resume.log");
  EXPECT_EQ(wait_for(spawn(resume, log)), 2);
  std::stringstream text;
  text << std::ifstream(log).rdbuf();
  EXPECT_NE(text.str().find("train.steps: differs from the config given"), std::string::npos)
      << text.str();
  // A schedule key of the objective, which the checkpointed step alone cannot reveal.
  const fs::path schedule_log = scratch("changed_schedule.log");
  std::vector<std::string> schedule = {"train", kConfig};
  schedule.insert(schedule.end(), kOverrides.begin(), kOverrides.end());
  schedule[2] = "train.steps=30";
  schedule.insert(schedule.end(),
                  {"policy.objective.lambda_warmup_steps=10", "--resume", run.string()});
  EXPECT_EQ(wait_for(spawn(schedule, schedule_log)), 2);
  EXPECT_NE(slurp(schedule_log).find("policy.objective.lambda_warmup_steps: differs"),
            std::string::npos)
      << slurp(schedule_log);
  // config.yaml edited after training, then resumed with the edited file itself (so the config
  // given equals config.yaml): the checkpoints' hash refuses it, and final.h5 stays as it was.
  const std::string final_before = slurp(run / "checkpoints/final.h5");
  {
    std::string edited = slurp(run / "config.yaml");
    const size_t at = edited.find("steps: 30");
    ASSERT_NE(at, std::string::npos) << edited;
    edited.replace(at, 9, "steps: 40");
    std::ofstream(run / "config.yaml") << edited;
  }
  const fs::path edited_log = scratch("edited_resume.log");
  EXPECT_EQ(wait_for(spawn({"train", "--resume", run.string()}, edited_log)), 2);
  EXPECT_NE(slurp(edited_log).find("trained with another config"), std::string::npos)
      << slurp(edited_log);
  EXPECT_EQ(slurp(run / "checkpoints/final.h5"), final_before);
  fs::remove_all(run);
}

// `efflow --version`, and run.json: who made a run (version, commit, host, threads, shards, the
// config's sources and each plugin's library), with a resume appended under "resumes".
TEST(RunRecord, VersionAndRunJsonSayWhatMadeTheRun) {
  const fs::path version_log = scratch("version.log");
  ASSERT_EQ(wait_for(spawn({"--version"}, version_log)), 0);
  EXPECT_EQ(slurp(version_log).rfind("efflow 0.1.0 (commit ", 0), 0u) << slurp(version_log);
  const fs::path run = scratch("record");
  std::vector<std::string> args = train_args(run);
  args[2] = "train.steps=30";
  ASSERT_EQ(wait_for(spawn(args, scratch("record.log"))), 0) << slurp(scratch("record.log"));
  auto record = nlohmann::json::parse(slurp(run / "run.json"));
  EXPECT_EQ(record["efflow_version"], "0.1.0");
  EXPECT_FALSE(record["git_commit"].get<std::string>().empty());
  EXPECT_EQ(record["threads"], 1);
  EXPECT_EQ(record["data_parallel"], 1);
  bool fabo = false;
  for (const auto& p : record["plugins"]) {
    fabo = fabo || (p["kind"] == "objective" && p["name"] == "fabo" &&
                    p["path"].get<std::string>().find("fabo") != std::string::npos);
  }
  EXPECT_TRUE(fabo) << record.dump();
  EXPECT_NE(record["config_sources"].dump().find("train.steps=30"), std::string::npos);
  // Resumed (a finished run resumes as a no-op): the session is appended.
  ASSERT_EQ(wait_for(spawn({"train", "--resume", run.string()}, scratch("record_resume.log"))), 0)
      << slurp(scratch("record_resume.log"));
  record = nlohmann::json::parse(slurp(run / "run.json"));
  ASSERT_EQ(record["resumes"].size(), 1u) << record.dump();
  EXPECT_EQ(record["resumes"][0]["from_step"], 30);
  fs::remove_all(run);
}

// An equivariant policy on push_t without the TCP's orientation observed: the demonstrations'
// rotation rows point one way and no observation does, so train says so (on stderr and in
// run.json) and trains anyway; with the shipped keys (robot0_eef_quat among them) it is silent.
TEST(RunRecord, AnActionDirectionNoObservationKeepsIsAWarning) {
  const fs::path data = scratch("push_t.hdf5");
  // 12 demos (11 in mask/train): goals and blocks at many headings, as a real dataset has
  // them; in a single demo the goal itself would point one fixed way.
  ASSERT_EQ(wait_for(spawn({"collect", "--task", "push_t", "--variant", "D1", "--episodes", "12",
                            "--out", data.string()},
                           scratch("push_t_collect.log"))),
            0)
      << slurp(scratch("push_t_collect.log"));
  auto train = [&](const std::string& name, std::vector<std::string> overrides) {
    const fs::path run = scratch(name), log = scratch(name + ".log");
    std::vector<std::string> args = {
        "train",
        std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/bullet_state.yaml",
        "task=push_t_d1",
        "policy=efficientflow_cpu",
        "data.path=" + data.string(),
        "policy.velocity_field.down_dims=[8,16]",
        "train.steps=1",
        "eval.episodes=1",
        "eval.max_steps=4",
        "eval.nfe=[1]"};
    args.insert(args.end(), overrides.begin(), overrides.end());
    args.insert(args.end(), {"--out", run.string()});
    EXPECT_EQ(wait_for(spawn(args, log)), 0) << slurp(log);
    const nlohmann::json record = nlohmann::json::parse(slurp(run / "run.json"));
    fs::remove_all(run);
    return std::make_pair(slurp(log), record);
  };
  const auto [warned, warned_record] =
      train("no_tcp_orientation",
            {"data.obs_keys=[robot0_pusher_pos,tblock_keypoints,goal_pos,goal_quat]"});
  EXPECT_NE(warned.find("efflow train: warning: action dims (3, 6), (4, 7) point one way in every "
                        "demonstration"),
            std::string::npos)
      << warned;
  EXPECT_NE(warned.find("robot0_eef_quat"), std::string::npos) << warned;
  ASSERT_EQ(warned_record["warnings"].size(), 1u) << warned_record.dump();
  const auto [quiet, quiet_record] = train("shipped_keys", {});
  EXPECT_EQ(quiet.find("warning"), std::string::npos) << quiet;
  EXPECT_FALSE(quiet_record.contains("warnings")) << quiet_record.dump();
  fs::remove(data);
}

// The log of a refused command: exactly one line, "efflow: error: ..." containing each of
// `names`.
void expect_one_line_error(const fs::path& log, const std::vector<std::string>& names) {
  const std::string text = slurp(log);
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 1) << text;
  EXPECT_EQ(text.rfind("efflow: error: ", 0), 0u) << text;
  for (const std::string& name : names) EXPECT_NE(text.find(name), std::string::npos) << text;
}

// Ctrl-C or SIGTERM during `efflow eval --video`: exit 130 with a message, and the earlier
// eval.json and videos stay byte for byte (the new ones were never published).
TEST(Eval, ASignalStopsItWithoutTouchingEarlierResults) {
  const fs::path data = scratch("eval_signal.hdf5"), run = scratch("eval_signal_run");
  ASSERT_EQ(wait_for(spawn({"collect", "--task", "lift", "--variant", "D0", "--episodes", "2",
                            "--out", data.string()},
                           scratch("eval_signal_collect.log"))),
            0);
  ASSERT_EQ(wait_for(spawn(
                {"train", std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/bullet_state.yaml",
                 "task=lift_d0", "policy=nonequi", "data.path=" + data.string(), "train.steps=2",
                 "train.warmup_steps=1", "eval.every=0", "eval.episodes=1", "eval.max_steps=4",
                 "--out", run.string()},
                scratch("eval_signal_train.log"))),
            0);
  const fs::path videos = run / "videos";
  ASSERT_EQ(wait_for(spawn(
                {"eval", run.string(), "--episodes", "1", "--nfe", "1", "--video", videos.string()},
                scratch("eval_first.log"))),
            0);
  std::vector<std::string> published;
  for (const auto& e : fs::directory_iterator(videos)) published.push_back(e.path().filename());
  ASSERT_EQ(published.size(), 1u);
  const std::string video_name = published.front();
  const std::string eval_json = slurp(run / "eval.json"), video = slurp(videos / video_name);
  ASSERT_FALSE(video.empty());
  const std::string record = slurp(run / "evals/final_nfe1_ep1.json");
  EXPECT_EQ(record, eval_json);
  // A toy run's flag is refused for a simulated task's run, not ignored; nothing is written.
  const fs::path toy_log = scratch("eval_toy.log");
  EXPECT_EQ(wait_for(spawn({"eval", run.string(), "--samples", "100"}, toy_log)), 2);
  expect_one_line_error(toy_log, {"--samples: applies to toy runs; ", "is a simulated-task run"});
  EXPECT_EQ(slurp(run / "eval.json"), eval_json);
  for (int signal : {SIGINT, SIGTERM}) {
    const fs::path log = scratch("eval_signal.log");
    const pid_t pid = spawn(
        {"eval", run.string(), "--episodes", "400", "--nfe", "1", "--video", videos.string()}, log);
    // Into the episodes (the video of episode 0 is being written).
    const auto start = std::chrono::steady_clock::now();
    bool writing = false;
    while (!writing && std::chrono::steady_clock::now() - start < std::chrono::seconds(60)) {
      for (const auto& e : fs::directory_iterator(videos)) {
        writing = writing || e.path().filename().string().find(".tmp-") != std::string::npos;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    EXPECT_TRUE(writing) << slurp(log);
    ::kill(pid, signal);
    EXPECT_EQ(wait_for(pid), 130) << slurp(log);
    EXPECT_NE(slurp(log).find("stopped by a signal"), std::string::npos) << slurp(log);
    EXPECT_EQ(slurp(run / "eval.json"), eval_json);
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(videos)) files.push_back(e.path().filename());
    EXPECT_EQ(files, std::vector<std::string>{video_name});
    EXPECT_EQ(slurp(videos / video_name), video);
    std::vector<std::string> records;
    for (const auto& e : fs::directory_iterator(run / "evals"))
      records.push_back(e.path().filename());
    EXPECT_EQ(records, std::vector<std::string>{"final_nfe1_ep1.json"});
    EXPECT_EQ(slurp(run / "evals/final_nfe1_ep1.json"), record);
  }
  fs::remove_all(run);
}

// A tiny lift run (2 collected demos: one in mask/train, one in mask/valid), 4 steps.
std::vector<std::string> lift_train_args(const fs::path& data, const fs::path& run,
                                         const std::vector<std::string>& extra) {
  std::vector<std::string> args = {
      "train",
      std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/bullet_state.yaml",
      "task=lift_d0",
      "policy=nonequi",
      "data.path=" + data.string(),
      "train.steps=4",
      "train.log_every=1",
      "train.warmup_steps=1",
      "eval.episodes=1",
      "eval.max_steps=4",
      "eval.nfe=[1]"};
  args.insert(args.end(), extra.begin(), extra.end());
  args.insert(args.end(), {"--out", run.string()});
  return args;
}

// The validation loss (the objective's terms on the mask/valid windows) is logged at every
// evaluation and at the end, shown in the progress and done lines, and measuring it (and the
// rollouts) leaves the weights as a run without evaluations during training has them.
TEST(Train, ValidationLossAtEveryEvaluationLeavesTheWeightsAlone) {
  const fs::path data = scratch("validation.hdf5"), run = scratch("validation_run"),
                 quiet = scratch("validation_quiet");
  ASSERT_EQ(wait_for(spawn({"collect", "--task", "lift", "--variant", "D0", "--episodes", "2",
                            "--out", data.string()},
                           scratch("validation_collect.log"))),
            0);
  const fs::path log = scratch("validation_train.log");
  ASSERT_EQ(wait_for(spawn(lift_train_args(data, run, {"eval.every=2"}), log)), 0) << slurp(log);
  ASSERT_EQ(wait_for(spawn(lift_train_args(data, quiet, {"eval.every=0"}),
                           scratch("validation_quiet.log"))),
            0);
  std::vector<int64_t> steps;
  std::ifstream metrics(run / "metrics.jsonl");
  for (std::string line; std::getline(metrics, line);) {
    const nlohmann::json j = nlohmann::json::parse(line);
    if (!j.contains("validation")) continue;
    steps.push_back(j["step"].get<int64_t>());
    const double loss = j["validation"]["loss"].get<double>();
    EXPECT_TRUE(std::isfinite(loss) && loss > 0) << line;
    EXPECT_TRUE(j["validation"].contains("acceleration")) << line;  // FABO's terms
  }
  EXPECT_EQ(steps, (std::vector<int64_t>{2, 4}));
  const std::string text = slurp(log);
  EXPECT_NE(text.find(" | val "), std::string::npos) << text;
  const size_t done = text.find("done: 4 steps, final loss ");
  ASSERT_NE(done, std::string::npos) << text;
  EXPECT_NE(text.find(" | val ", done), std::string::npos) << text;
  EXPECT_NE(text.find("success nfe1 ", done), std::string::npos) << text;
  // A loss of order 1e-5 shows its digits, not 0.0000.
  EXPECT_EQ(text.find("loss 0.0000 "), std::string::npos) << text;
  const nn::Archive a = nn::load_archive((run / "checkpoints/final.h5").string());
  const nn::Archive b = nn::load_archive((quiet / "checkpoints/final.h5").string());
  const std::vector<std::string> names = a.names_in("model/params");
  ASSERT_FALSE(names.empty());
  for (const std::string& name : names) {
    EXPECT_EQ(a.get("model/params/" + name).to_vector(), b.get("model/params/" + name).to_vector())
        << name;
  }
  EXPECT_EQ(a.string_attribute("rng"), b.string_attribute("rng"));
  fs::remove_all(run);
  fs::remove_all(quiet);
  fs::remove(data);
}

// `efflow eval --video`: the first episodes of every NFE, each camera view --video-size pixels,
// named by NFE, episode and outcome; each evaluation kept in its own evals/ file.
TEST(Eval, VideosOfEveryNfeNamedByOutcomeAndOneRecordPerEvaluation) {
  const fs::path data = scratch("videos.hdf5"), run = scratch("videos_run");
  ASSERT_EQ(wait_for(spawn({"collect", "--task", "lift", "--variant", "D0", "--episodes", "2",
                            "--out", data.string()},
                           scratch("videos_collect.log"))),
            0);
  ASSERT_EQ(wait_for(spawn(lift_train_args(data, run, {}), scratch("videos_train.log"))), 0);
  const fs::path videos = run / "videos", log = scratch("videos_eval.log");
  ASSERT_EQ(wait_for(spawn({"eval", run.string(), "--episodes", "2", "--nfe", "1,2", "--video",
                            videos.string(), "--video-size", "48"},
                           log)),
            0)
      << slurp(log);
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(videos)) files.push_back(e.path().filename());
  std::sort(files.begin(), files.end());
  ASSERT_EQ(files.size(), 4u);
  const std::vector<std::string> stems = {"nfe1_episode0", "nfe1_episode1", "nfe2_episode0",
                                          "nfe2_episode1"};
  const nlohmann::json record = nlohmann::json::parse(slurp(run / "evals/final_nfe1-2_ep2.json"));
  for (size_t i = 0; i < files.size(); ++i) {
    const nlohmann::json& result = record["results"][i / 2];
    const bool success = result["episodes"][i % 2]["success"].get<bool>();
    EXPECT_EQ(files[i], stems[i] + (success ? "_success" : "_failure") + ".mp4");
    cv::VideoCapture capture((videos / files[i]).string());
    ASSERT_TRUE(capture.isOpened()) << files[i];
    EXPECT_EQ(capture.get(cv::CAP_PROP_FRAME_HEIGHT), 48) << files[i];
    // lift's cameras side by side, 48 pixels each.
    const double width = capture.get(cv::CAP_PROP_FRAME_WIDTH);
    EXPECT_TRUE(width >= 48 && static_cast<int>(width) % 48 == 0) << width;
    EXPECT_GT(capture.get(cv::CAP_PROP_FRAME_COUNT), 20) << files[i];  // the last frame held 20x
  }
  EXPECT_EQ(record["videos"].size(), 4u);
  EXPECT_EQ(slurp(run / "eval.json"), slurp(run / "evals/final_nfe1-2_ep2.json"));
  // Another evaluation keeps its own file; eval.json follows the latest.
  ASSERT_EQ(wait_for(spawn({"eval", run.string(), "--episodes", "1", "--nfe", "1"}, log)), 0)
      << slurp(log);
  EXPECT_TRUE(fs::exists(run / "evals/final_nfe1-2_ep2.json"));
  EXPECT_EQ(slurp(run / "eval.json"), slurp(run / "evals/final_nfe1_ep1.json"));
  // --video-size and --videos without --video are refused, not ignored.
  EXPECT_EQ(wait_for(spawn({"eval", run.string(), "--video-size", "48"}, log)), 2);
  expect_one_line_error(log, {"--video-size", "--video"});
  EXPECT_EQ(wait_for(spawn({"eval", run.string(), "--videos", "1"}, log)), 2);
  expect_one_line_error(log, {"--videos", "--video"});
  // --videos 1: of two episodes, only the first is filmed.
  const fs::path one = run / "one_video";
  ASSERT_EQ(wait_for(spawn({"eval", run.string(), "--episodes", "2", "--nfe", "1", "--video",
                            one.string(), "--videos", "1", "--video-size", "32"},
                           log)),
            0)
      << slurp(log);
  std::vector<std::string> filmed;
  for (const auto& e : fs::directory_iterator(one)) filmed.push_back(e.path().filename());
  ASSERT_EQ(filmed.size(), 1u);
  EXPECT_EQ(filmed[0].rfind("nfe1_episode0_", 0), 0u) << filmed[0];
  fs::remove_all(run);
  fs::remove(data);
}

TEST(TrainErrors, DatasetWithoutAConfiguredKeyNamesFileDemoAndKey) {
  const fs::path data = scratch("lift.hdf5"), run = scratch("missing_key_run");
  ASSERT_EQ(wait_for(spawn({"collect", "--task", "lift", "--variant", "D0", "--episodes", "2",
                            "--out", data.string()},
                           scratch("collect.log"))),
            0);
  // push_t's observation keys, read from a lift file: the first one is not there.
  const fs::path log = scratch("missing_key.log");
  EXPECT_EQ(
      wait_for(spawn(
          {"train", std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/bullet_state.yaml",
           "task=push_t_d1", "data.path=" + data.string(), "train.steps=2", "--out", run.string()},
          log)),
      2);
  expect_one_line_error(log, {data.string(), "data/demo_0", "obs/robot0_pusher_pos"});
  EXPECT_FALSE(fs::exists(run));
  // Image observations from a file collected without images, and a camera the task lacks.
  const fs::path image_log = scratch("missing_images.log");
  EXPECT_EQ(wait_for(spawn(
                {"train", std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/bullet_state.yaml",
                 "task=lift_d0", "obs=image", "data.path=" + data.string(), "train.steps=2",
                 "--out", run.string()},
                image_log)),
            2);
  expect_one_line_error(image_log,
                        {data.string(), "data/demo_0", "obs/agentview_image", "--images"});
  EXPECT_EQ(wait_for(spawn(
                {"train", std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/bullet_state.yaml",
                 "task=lift_d0", "obs=image", "data.cameras=[frontview]",
                 "data.path=" + data.string(), "train.steps=2", "--out", run.string()},
                image_log)),
            2);
  expect_one_line_error(image_log,
                        {"data.cameras", "frontview", "agentview, robot0_eye_in_hand, birdview"});
  EXPECT_FALSE(fs::exists(run));
  fs::remove(data);
}

// The one-step recipe's options outside their domains, and combinations that cannot train,
// are refused before anything is written, naming the key.
TEST(TrainErrors, RecipeOptionsOutsideTheirDomainsNameTheKey) {
  const fs::path run = scratch("bad_recipe");
  const std::string ddpm = std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/toy_ddpm.yaml";
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{kConfig, "policy.objective.time_embedding_scale=0"},
       "policy.objective.time_embedding_scale"},
      {{kConfig, "policy.objective.time_embedding_scale=-.inf"},
       "policy.objective.time_embedding_scale"},
      {{kConfig, "policy.objective.time_embedding_scale=.nan"},
       "policy.objective.time_embedding_scale"},
      {{kConfig, "train.steps=400", "policy.objective.lambda_warmup_steps=300",
        "policy.objective.lambda_ramp_steps=101"},
       "policy.objective.lambda_warmup_steps"},
      {{kConfig, "policy.prediction=clean_action", "policy.prediction_clamp=1"},
       "policy.prediction_clamp"},
      {{kConfig, "policy.prediction_clamp=0"}, "policy.prediction_clamp"},
      {{kConfig, "policy.prediction=x0"}, "policy.prediction"},
      {{ddpm, "policy.prediction=clean_action"}, "policy.prediction"},
      {{kConfig, "policy.objective.t_schedule=cosine"}, "policy.objective.t_schedule"},
      // Out of range is refused, never wrapped or read as "off".
      {{kConfig, "train.seed=-1"}, "train.seed"},
      {{kConfig, "train.ema_max=0"}, "train.ema_max"},
      {{kConfig, "train.ema_power=-1"}, "train.ema_power"},
      {{kConfig, "train.grad_clip_norm=-1"}, "train.grad_clip_norm"},
  };
  for (const auto& [overrides, key] : cases) {
    std::vector<std::string> args = {"train"};
    args.insert(args.end(), overrides.begin(), overrides.end());
    args.insert(args.end(), {"--out", run.string()});
    const fs::path log = scratch("bad_recipe.log");
    EXPECT_EQ(wait_for(spawn(args, log)), 2) << overrides.back();
    expect_one_line_error(log, {key + ": "});
    EXPECT_FALSE(fs::exists(run)) << overrides.back();
  }
}

// Command-line numbers and the thread setting: refused whole, never wrapped or cut short.
TEST(TrainErrors, BentNumbersOnTheCommandLineAreRefused) {
  const fs::path log = scratch("bent.log");
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"collect", "--task", "lift", "--seed", "-1", "--out", scratch("x.hdf5").string()},
       "--seed"},
      {{"collect", "--task", "lift", "--seed", "99999999999999999999", "--out",
        scratch("x.hdf5").string()},
       "--seed"},
      {{"render", "--task", "lift", "--rotation", "nan", "--out", scratch("x.png").string()},
       "--rotation"},
  };
  for (const auto& [args, key] : cases) {
    EXPECT_EQ(wait_for(spawn(args, log)), 2) << args[0];
    expect_one_line_error(log, {key + ": "});
  }
  EXPECT_FALSE(fs::exists(scratch("x.hdf5")));
  EXPECT_FALSE(fs::exists(scratch("x.png")));
  EXPECT_EQ(
      wait_for(spawn(train_args(scratch("bent_run")), log, {}, {{"EFFLOW_NUM_THREADS", "2abc"}})),
      2);
  expect_one_line_error(log, {"EFFLOW_NUM_THREADS: expected an integer 1..1024, got '2abc'"});
  EXPECT_FALSE(fs::exists(scratch("bent_run")));
}

TEST(TrainErrors, CheckpointFromAnotherConfigIsRefusedWithoutWritingEval) {
  const fs::path run = scratch("ours"), other = scratch("other");
  std::vector<std::string> ours = train_args(run), theirs = train_args(other);
  ours[2] = theirs[2] = "train.steps=2";
  theirs.insert(theirs.begin() + 3, "policy.velocity_field.hidden_dims=[32]");
  ASSERT_EQ(wait_for(spawn(ours, scratch("ours.log"))), 0);
  ASSERT_EQ(wait_for(spawn(theirs, scratch("other.log"))), 0);
  fs::copy_file(other / "checkpoints" / "final.h5", run / "checkpoints" / "final.h5",
                fs::copy_options::overwrite_existing);
  const fs::path log = scratch("foreign.log");
  EXPECT_EQ(wait_for(spawn({"eval", run.string(), "--nfe", "1"}, log)), 2);
  expect_one_line_error(log, {(run / "checkpoints" / "final.h5").string(), "another config"});
  EXPECT_FALSE(fs::exists(run / "eval.json"));
  fs::remove_all(run);
  fs::remove_all(other);
}

// A checkpoint found by fuzz_checkpoint on which HDF5 1.10.8 segfaults when a fresh efflow
// process reads it in-process (tests/data/hostile): eval reads it in a child process first, so
// it is one line, exit 2, and no eval.json.
TEST(TrainErrors, CheckpointThatCrashesHdf5IsOneLine) {
  const fs::path run = scratch("crashing_checkpoint");
  std::vector<std::string> args = train_args(run);
  args[2] = "train.steps=2";
  ASSERT_EQ(wait_for(spawn(args, scratch("crashing_train.log"))), 0);
  const fs::path final_checkpoint = run / "checkpoints" / "final.h5";
  fs::copy_file(EFFLOW_TEST_DATA_DIR "/data/hostile/checkpoint_segv_in_hdf5.h5", final_checkpoint,
                fs::copy_options::overwrite_existing);
  const fs::path log = scratch("crashing_eval.log");
  EXPECT_EQ(wait_for(spawn({"eval", run.string(), "--nfe", "1"}, log)), 2);
  // The file corrupts HDF5's heap: whether that ends in SIGSEGV or in an HDF5 error depends on
  // the heap's layout (CI's machine has seen both). Either way it is one line naming the file.
  expect_one_line_error(log, {final_checkpoint.string()});
  const std::string text = slurp(log);
  if (text.find("crashed") != std::string::npos) {
    EXPECT_NE(text.find("'" + final_checkpoint.string() + "': damaged file: the HDF5 library " +
                        "crashed reading it (SIGSEGV in the child process)"),
              std::string::npos)
        << text;
  }
  EXPECT_FALSE(fs::exists(run / "eval.json"));
  fs::remove_all(run);
}

TEST(TrainErrors, UnwritableRunDirectoryIsRefusedBeforeAnythingIsWritten) {
  // A run directory below a regular file cannot be created, even by root.
  const fs::path file = scratch("a_file");
  std::ofstream(file) << "not a directory\n";
  std::vector<fs::path> refused = {file / "run"};
  // Without write permission on the parent (root writes anyway, so only as another user).
  const fs::path locked = scratch("locked");
  fs::create_directories(locked);
  fs::permissions(locked, fs::perms::owner_read | fs::perms::owner_exec);
  if (::geteuid() != 0) refused.push_back(locked / "run");
  for (const fs::path& run : refused) {
    std::vector<std::string> args = train_args(run);
    args[2] = "train.steps=2";
    const fs::path log = scratch("unwritable.log");
    EXPECT_EQ(wait_for(spawn(args, log)), 2) << run;
    expect_one_line_error(log, {run.string(), "cannot create the run directory"});
    EXPECT_FALSE(fs::exists(run)) << run;
  }
  EXPECT_TRUE(fs::is_empty(locked));
  fs::permissions(locked, fs::perms::owner_all);
  fs::remove_all(locked);
  fs::remove(file);
}

// `efflow eval` refuses a run whose config.yaml was edited after training (here the objective:
// the weights are the same shape, so only the stored config hash can tell) and a checkpoint
// holding a non-finite weight, naming the file (and the tensor); no eval.json is written.
TEST(TrainErrors, EditedConfigAndNonFiniteWeightsAreRefusedByEval) {
  const fs::path run = scratch("edited");
  std::vector<std::string> args = train_args(run);
  args[2] = "train.steps=2";
  ASSERT_EQ(wait_for(spawn(args, scratch("edited_train.log"))), 0);
  const fs::path log = scratch("edited_eval.log");
  ASSERT_EQ(wait_for(spawn({"eval", run.string(), "--nfe", "1"}, log)), 0) << slurp(log);
  fs::remove(run / "eval.json");
  // The flags of simulated-task runs are refused for a toy run, not ignored.
  for (const char* flag : {"--video", "--checkpoint", "--sampler"}) {
    EXPECT_EQ(wait_for(spawn({"eval", run.string(), flag, "x"}, log)), 2) << flag;
    expect_one_line_error(log, {std::string(flag) + ": applies to runs of a simulated task; ",
                                run.string() + " is a toy run (its flags: --nfe, --samples"});
  }
  EXPECT_FALSE(fs::exists(run / "eval.json"));

  const fs::path config = run / "config.yaml";
  const std::string original = slurp(config);
  std::string edited = original;
  // A value that still validates (config.yaml lists every default, so another objective type
  // would be refused for the old one's parameters before the hash is checked).
  const size_t at = edited.find("\n  lr: ");
  ASSERT_NE(at, std::string::npos) << original;
  edited.replace(at, edited.find('\n', at + 1) - at, "\n  lr: 0.5");
  std::ofstream(config) << edited;
  EXPECT_EQ(wait_for(spawn({"eval", run.string(), "--nfe", "1"}, log)), 2);
  expect_one_line_error(log, {(run / "checkpoints" / "final.h5").string(), "another config"});
  EXPECT_FALSE(fs::exists(run / "eval.json"));
  std::ofstream(config) << original;

  const std::string final_h5 = (run / "checkpoints" / "final.h5").string();
  nn::Archive archive = nn::load_archive(final_h5);
  const std::string name = archive.names_in("ema/params").front();
  Tensor poisoned = archive.get("ema/params/" + name).clone();
  poisoned.data<float>()[0] = std::numeric_limits<float>::quiet_NaN();
  archive.put("ema/params/" + name, poisoned);
  save_archive(archive, final_h5);
  EXPECT_EQ(wait_for(spawn({"eval", run.string(), "--nfe", "1"}, log)), 2);
  expect_one_line_error(log, {final_h5, name, "non-finite"});
  EXPECT_FALSE(fs::exists(run / "eval.json"));
  fs::remove_all(run);
}

// A run that fails before its first checkpoint leaves no run directory, neither the default
// runs/<name>/<timestamp> nor an --out one; a run that diverges after a checkpoint keeps it and
// says where it is. lr 1e30 makes the toy loss non-finite within a few steps.
TEST(TrainErrors, FailedRunsLeaveNoRunDirectoryAndDivergedOnesSayWhereTheirCheckpointIs) {
  const std::string config = std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/toy_cfm.yaml";
  const std::vector<std::string> diverging = {"train", config, "train.lr=1e30", "train.steps=50"};
  const fs::path cwd = scratch("default_dir_cwd");
  fs::create_directories(cwd);
  const fs::path log = scratch("diverged.log");
  EXPECT_EQ(wait_for(spawn(diverging, log, cwd)), 2);
  expect_one_line_error(log, {"training diverged", "no checkpoint was written"});
  const fs::path runs = cwd / "runs";
  if (fs::exists(runs)) {
    for (const auto& name : fs::directory_iterator(runs))
      EXPECT_TRUE(fs::is_empty(name.path())) << name.path() << " holds a run directory";
  }

  const fs::path out = scratch("diverged_out");
  std::vector<std::string> args = diverging;
  args.insert(args.end(), {"--out", out.string()});
  EXPECT_EQ(wait_for(spawn(args, log)), 2);
  EXPECT_FALSE(fs::exists(out));

  // An existing empty --out folder stays, empty.
  fs::create_directories(out);
  EXPECT_EQ(wait_for(spawn(args, log)), 2);
  EXPECT_TRUE(fs::is_empty(out));
  fs::remove_all(out);

  args.insert(args.begin() + 2, "train.checkpoint_every=1");
  EXPECT_EQ(wait_for(spawn(args, log)), 2);
  const std::string latest = (out / "checkpoints" / "latest.h5").string();
  expect_one_line_error(log, {"training diverged", "the last checkpoint before it is " + latest});
  EXPECT_TRUE(fs::exists(latest));
  fs::remove_all(out);
  fs::remove_all(cwd);
}

}  // namespace
}  // namespace efflow
