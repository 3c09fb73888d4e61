// Sweeps: a sweep file expands into the grid's jobs (exclude, include, validation naming the job
// and key); a sweep directory taken up again refuses a changed grid and adds new jobs; the local
// backend runs every job in worker processes, skips finished ones on a rerun, resumes jobs
// stopped by Ctrl-C, and keeps failed ones failed until --retry-failed. The Slurm backend is run
// on a real cluster (scripts/local-slurm.sh up; skipped without one unless EFFLOW_REQUIRE_SLURM
// is set, as in CI): every job of a sweep runs as an array task, and a task stopped by SIGTERM
// checkpoints, requeues itself and finishes.
#include "efflow/lab/sweep.h"

#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <set>
#include <thread>

#include "efflow/base/error.h"
#include "efflow_process.h"

namespace efflow {
namespace {

namespace fs = std::filesystem;
using test_process::slurp;
using test_process::spawn;
using test_process::wait_for;

const std::string kToyCfm = std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/toy_cfm.yaml";

class SweepTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("efflow_sweep_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    // Array tasks of a failed Slurm test must not outlive it; only this test's own (tests run
    // side by side, and each array is named after its sweep file).
    for (const std::string& name : slurm_arrays_) {
      if (std::system(("scancel --name=efflow-" + name + " 2>/dev/null").c_str())) {
      }
    }
    fs::remove_all(dir_);
  }

  // A sweep file in the test's folder: `body` follows the experiment line.
  std::string sweep_file(const std::string& name, const std::string& body) {
    const fs::path path = dir_ / (name + ".yaml");
    std::ofstream(path) << "experiment: " << kToyCfm << "\n" << body;
    return path.string();
  }
  // A sweep file whose Slurm array TearDown cancels if the test fails.
  std::string slurm_sweep_file(const std::string& name, const std::string& body) {
    slurm_arrays_.push_back(name);
    return sweep_file(name, body);
  }
  std::string refusal(const std::string& file) {
    try {
      load_sweep(file, Registry::global());
    } catch (const UserError& e) {
      return e.what();
    }
    return "";
  }
  fs::path dir_;
  std::vector<std::string> slurm_arrays_;  // sweep names submitted to Slurm
};

std::vector<std::string> names(const SweepSpec& spec) {
  std::vector<std::string> out;
  for (const SweepJob& job : spec.jobs) out.push_back(job.name);
  return out;
}

TEST_F(SweepTest, GridExpandsInOrderWithExcludeAndInclude) {
  const SweepSpec spec = load_sweep(
      sweep_file("grid",
                 "overrides: {train: {steps: 20}}\n"
                 "grid:\n"
                 "  policy: {objective: {type: [cfm, fabo]}}\n"
                 "  train: {seed: [0, 1, 2]}\n"
                 "exclude: [{policy: {objective: {type: fabo}}, train: {seed: 2}}]\n"
                 "include: [{policy: {objective: {type: meanflow}}, train: {seed: 7}}]\n"),
      Registry::global());
  EXPECT_EQ(names(spec), (std::vector<std::string>{
                             "000_objective=cfm_seed=0", "001_objective=cfm_seed=1",
                             "002_objective=cfm_seed=2", "003_objective=fabo_seed=0",
                             "004_objective=fabo_seed=1", "005_objective=meanflow_seed=7"}));
  EXPECT_EQ(
      spec.jobs[4].overrides,
      (std::vector<std::string>{"train.steps=20", "policy.objective.type=fabo", "train.seed=1"}));
  EXPECT_EQ(spec.experiment, kToyCfm);
  // Different jobs resolve to different configs; the hash is of the resolved config.
  EXPECT_NE(spec.jobs[0].config_hash, spec.jobs[1].config_hash);
  EXPECT_EQ(
      spec.jobs[0].config_hash,
      load_sweep(sweep_file("again",
                            "overrides: {train: {steps: 20}}\n"
                            "grid: {policy: {objective: {type: [cfm]}}, train: {seed: [0]}}\n"),
                 Registry::global())
          .jobs[0]
          .config_hash);
}

TEST_F(SweepTest, BadSweepFilesNameTheJobOrTheKey) {
  // A value the experiment refuses: the job and the key are named, before anything is run.
  std::string what = refusal(sweep_file("bad_value", "grid: {train: {steps: [10, -1]}}\n"));
  EXPECT_NE(what.find("job 001_steps=-1"), std::string::npos) << what;
  EXPECT_NE(what.find("train.steps"), std::string::npos) << what;
  what = refusal(sweep_file("bad_plugin", "grid: {policy: {objective: {type: [cfm, nosuch]}}}\n"));
  EXPECT_NE(what.find("job 001_objective=nosuch"), std::string::npos) << what;
  what = refusal(sweep_file("unknown_key", "grids: {train: {seed: [0]}}\n"));
  EXPECT_NE(what.find("grids"), std::string::npos) << what;
  what = refusal(sweep_file("not_a_list", "grid: {train: {seed: 3}}\n"));
  EXPECT_NE(what.find("train.seed"), std::string::npos) << what;
  what = refusal(sweep_file("exclude_key",
                            "grid: {train: {seed: [0]}}\n"
                            "exclude: [{train: {steps: 5}}]\n"));
  EXPECT_NE(what.find("train.steps"), std::string::npos) << what;
  what = refusal(sweep_file("empty", "overrides: {train: {steps: 5}}\n"));
  EXPECT_NE(what.find("no jobs"), std::string::npos) << what;
  // Values repeated in a grid train the same jobs twice; an exclude rule that matches nothing
  // is a typo; resources that would wrap when narrowed.
  what = refusal(sweep_file("twice", "grid: {train: {seed: [0, 1, 0]}}\n"));
  EXPECT_NE(what.find("'0' is already a value of train.seed"), std::string::npos) << what;
  what = refusal(sweep_file("exclude_nothing",
                            "grid: {train: {seed: [0, 1]}}\n"
                            "exclude: [{train: {seed: 7}}]\n"));
  EXPECT_NE(what.find("matches no job of the grid"), std::string::npos) << what;
  what = refusal(
      sweep_file("threads_wrap", "grid: {train: {seed: [0]}}\nresources: {threads: 4294967297}\n"));
  EXPECT_NE(what.find("expected an integer in 1..1024"), std::string::npos) << what;
  what = refusal(sweep_file("parallel_wrap",
                            "grid: {train: {seed: [0]}}\nresources: {max_parallel: 4294967296}\n"));
  EXPECT_NE(what.find("max_parallel"), std::string::npos) << what;
  // A million jobs would be validated one by one for many minutes: refused at once, naming the
  // grid's size and the limit.
  std::string seeds, steps;
  for (int i = 0; i < 1000; ++i) {
    seeds += (i ? ", " : "") + std::to_string(i);
    steps += (i ? ", " : "") + std::to_string(i + 1);
  }
  const auto start = std::chrono::steady_clock::now();
  what = refusal(
      sweep_file("huge", "grid: {train: {seed: [" + seeds + "], steps: [" + steps + "]}}\n"));
  EXPECT_NE(what.find("grid: the grid has 1000000 jobs (1000 x 1000), more than a sweep may have "
                      "(10000)"),
            std::string::npos)
      << what;
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 20.0);
  std::ofstream(dir_ / "missing.yaml") << "experiment: nowhere.yaml\ngrid: {train: {seed: [0]}}\n";
  what = refusal((dir_ / "missing.yaml").string());
  EXPECT_NE(what.find("nowhere.yaml"), std::string::npos) << what;
}

TEST_F(SweepTest, ASweepDirectoryRefusesAChangedGridAndAddsNewJobs) {
  const std::string out = (dir_ / "sweep").string();
  const Registry& registry = Registry::global();
  const std::string two = "grid: {train: {seed: [0, 1]}}\n";
  prepare_sweep_dir(load_sweep(sweep_file("two", two), registry), out);
  std::vector<std::string> added;
  const SweepSpec same =
      prepare_sweep_dir(load_sweep(sweep_file("two", two), registry), out, &added);
  EXPECT_TRUE(added.empty());
  EXPECT_EQ(same.jobs.size(), 2u);
  const SweepSpec more = prepare_sweep_dir(
      load_sweep(sweep_file("three", "grid: {train: {seed: [0, 1, 5]}}\n"), registry), out, &added);
  EXPECT_EQ(added, (std::vector<std::string>{"002_seed=5"}));
  EXPECT_EQ(names(read_sweep_dir(out)), names(more));
  try {
    prepare_sweep_dir(load_sweep(sweep_file("fewer", "grid: {train: {seed: [0, 5]}}\n"), registry),
                      out);
    ADD_FAILURE() << "a grid without a job of the sweep directory was accepted";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("001_seed=1"), std::string::npos) << e.what();
  }
  try {
    prepare_sweep_dir(
        load_sweep(sweep_file("changed", "overrides: {train: {steps: 9}}\n" + two), registry), out);
    ADD_FAILURE() << "jobs resolving to other configs were accepted";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("no longer in the sweep"), std::string::npos) << e.what();
  }
}

// Manifests are untrusted (archived sweeps are copied around): a job name that leads out of the
// sweep, repeats or is out of order is refused before anything is removed; --out never writes
// into a folder that is not a sweep's.
TEST_F(SweepTest, HostileManifestsAndForeignFoldersAreRefused) {
  const Registry& registry = Registry::global();
  const std::string out = (dir_ / "sweep").string();
  prepare_sweep_dir(load_sweep(sweep_file("two", "grid: {train: {seed: [0, 1]}}\n"), registry),
                    out);
  const fs::path victim = dir_ / "victim";
  fs::create_directories(victim);
  std::ofstream(victim / "precious.txt") << "keep me";
  const std::string manifest = test_process::slurp(fs::path(out) / "sweep.json");
  auto with_manifest = [&](const std::string& from, const std::string& to) {
    std::string edited = manifest;
    const size_t at = edited.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) edited.replace(at, from.size(), to);
    std::ofstream(fs::path(out) / "sweep.json") << edited;
  };
  auto refused = [&](const std::string& expect) {
    try {
      read_sweep_dir(out);
      ADD_FAILURE() << "accepted a manifest that should say: " << expect;
    } catch (const UserError& e) {
      EXPECT_NE(std::string(e.what()).find(expect), std::string::npos) << e.what();
    }
    // Not even a job run removes anything: the manifest is read first.
    EXPECT_THROW(run_sweep_job(out, 0, registry, nullptr), UserError);
    EXPECT_TRUE(fs::exists(victim / "precious.txt"));
  };
  with_manifest("\"001_seed=1\"", "\"../../victim\"");
  refused("name '../../victim'");
  with_manifest("\"001_seed=1\"", "\"000_seed=0\"");
  refused("is another job's too");
  with_manifest("\"index\": 1", "\"index\": 7");
  refused("index 7, expected 1");
  with_manifest("\"max_parallel\": 0", "\"max_parallel\": 4294967296");
  refused("resources.max_parallel");
  std::ofstream(fs::path(out) / "sweep.json") << manifest;
  EXPECT_NO_THROW(read_sweep_dir(out));

  // A folder with files that is not a sweep: refused, untouched.
  try {
    prepare_sweep_dir(load_sweep(sweep_file("into", "grid: {train: {seed: [0]}}\n"), registry),
                      victim.string());
    ADD_FAILURE() << "wrote a sweep into a foreign folder";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("not empty and not a sweep directory"), std::string::npos)
        << e.what();
  }
  std::vector<std::string> left;
  for (const auto& e : fs::directory_iterator(victim)) left.push_back(e.path().filename());
  EXPECT_EQ(left, std::vector<std::string>{"precious.txt"});
}

// A dataset that is not there is refused by --dry-run and `efflow config` as the job would
// refuse it when it runs: one line naming the job, the key data.path and the path, exit 2.
TEST_F(SweepTest,
       DryRunAndConfigRefuseAMissingDatasetOrOneThePolicyCannotTypeNamingTheJobKeyAndPath) {
  const std::string experiment =
      std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/bullet_state.yaml";
  const fs::path present = dir_ / "present.hdf5", absent = dir_ / "absent.hdf5";
  ASSERT_EQ(wait_for(spawn({"collect", "--task", "lift", "--variant", "D0", "--episodes", "3",
                            "--out", present.string()},
                           dir_ / "collect.log")),
            0)
      << slurp(dir_ / "collect.log");
  const fs::path file = dir_ / "data.yaml";
  std::ofstream(file) << "experiment: " << experiment << "\n"
                      << "overrides: {task: lift_d0}\n"
                      << "grid: {data: {path: [" << present.string() << ", " << absent.string()
                      << "]}}\n";
  const fs::path out = dir_ / "out";
  EXPECT_EQ(wait_for(spawn({"sweep", file.string(), "--dry-run", "--out", out.string()},
                           dir_ / "dry.log")),
            2);
  const std::string dry = slurp(dir_ / "dry.log");
  EXPECT_NE(dry.find("job 001_path="), std::string::npos) << dry;
  EXPECT_NE(dry.find("data.path: no dataset file '" + absent.string() + "'"), std::string::npos)
      << dry;
  EXPECT_EQ(std::count(dry.begin(), dry.end(), '\n'), 1) << dry;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_EQ(wait_for(spawn({"config", experiment, "task=lift_d0", "data.path=" + absent.string()},
                           dir_ / "config.log")),
            2);
  const std::string config = slurp(dir_ / "config.log");
  EXPECT_NE(config.find("data.path: no dataset file '" + absent.string() + "'"), std::string::npos)
      << config;
  EXPECT_EQ(wait_for(spawn({"config", experiment, "task=lift_d0", "data.path=" + present.string()},
                           dir_ / "present.log")),
            0)
      << slurp(dir_ / "present.log");
  // What only the data decides is refused before any work too: here an observation that does
  // not turn with the scene, which the equivariant encoder cannot type (train refuses it when
  // it builds the policy). The same key with the non-equivariant policy passes.
  const std::string untypeable = "data.obs_keys=[robot0_eef_pos, robot0_joint_pos]";
  const fs::path untypeable_sweep = dir_ / "untypeable.yaml";
  std::ofstream(untypeable_sweep) << "experiment: " << experiment << "\n"
                                  << "overrides: {task: lift_d0, data: {path: " << present.string()
                                  << ", obs_keys: [robot0_eef_pos, robot0_joint_pos]}}\n"
                                  << "grid: {train: {seed: [0, 1]}}\n";
  for (const std::string command : {"config", "dry-run"}) {
    std::vector<std::string> args =
        command == "config"
            ? std::vector<std::string>{"config", experiment, "task=lift_d0",
                                       "data.path=" + present.string(), untypeable}
            : std::vector<std::string>{"sweep", untypeable_sweep.string(), "--dry-run", "--out",
                                       (dir_ / "untypeable_out").string()};
    const fs::path log = dir_ / (command + "_untypeable.log");
    EXPECT_EQ(wait_for(spawn(args, log)), 2) << command << ": " << slurp(log);
    const std::string text = slurp(log);
    EXPECT_NE(text.find("observation 'robot0_joint_pos' does not turn with the scene"),
              std::string::npos)
        << text;
    EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 1) << text;
  }
  EXPECT_EQ(wait_for(spawn({"config", experiment, "task=lift_d0", "policy=nonequi",
                            "data.path=" + present.string(), untypeable},
                           dir_ / "nonequi.log")),
            0)
      << slurp(dir_ / "nonequi.log");
}

// Two drivers taking up one sweep directory at once (two `efflow sweep FILE --out DIR` started
// together: each reads sweep.json, appends its new jobs and writes it back) take turns on the
// manifest lock, so neither's jobs are lost. Each round, two processes run the drivers' step
// (prepare_sweep_dir) released at the same moment: one with the jobs so far and job 2i, the
// other with job 2i + 1 as well. The first may be refused (the second went first and its job
// 2i + 1 is not in the first's grid); whichever succeeded must find all its jobs in sweep.json.
TEST_F(SweepTest, TwoDriversAddingJobsAtOnceLoseNone) {
  const std::string out = (dir_ / "sweep").string();
  const std::string file = sweep_file("shared", "grid: {train: {seed: [0]}}\n");
  auto spec_of = [&](int jobs) {
    SweepSpec spec;
    spec.file = file;
    spec.name = "shared";
    spec.experiment = kToyCfm;
    for (int i = 0; i < jobs; ++i) {
      SweepJob job;
      job.index = i;
      job.labels = {{"train.seed", std::to_string(i)}};
      job.name = "seed=" + std::to_string(i);
      job.overrides = {"train.seed=" + std::to_string(i)};
      job.config_hash = "hash" + std::to_string(i);
      spec.jobs.push_back(job);
    }
    return spec;
  };
  auto seeds_in_manifest = [&] {
    std::set<std::string> seeds;
    for (const SweepJob& job : read_sweep_dir(out).jobs) seeds.insert(job.overrides.back());
    return seeds;
  };
  constexpr int kRounds = 40;
  int both_succeeded = 0;
  for (int round = 0; round < kRounds; ++round) {
    int go[2];
    ASSERT_EQ(::pipe(go), 0);
    pid_t drivers[2];
    for (int d = 0; d < 2; ++d) {
      const SweepSpec spec = spec_of(2 * round + 1 + d);
      drivers[d] = ::fork();
      if (drivers[d] == 0) {
        ::close(go[1]);
        char start;
        if (::read(go[0], &start, 1) < 0) std::_Exit(5);  // released together
        try {
          prepare_sweep_dir(spec, out);
        } catch (const UserError&) {
          std::_Exit(2);
        }
        std::_Exit(0);
      }
    }
    ::close(go[0]);
    ::close(go[1]);  // EOF releases both at once
    int codes[2];
    for (int d = 0; d < 2; ++d) codes[d] = wait_for(drivers[d]);
    ASSERT_EQ(codes[1], 0) << "round " << round << ": the driver with every job was refused";
    ASSERT_TRUE(codes[0] == 0 || codes[0] == 2) << codes[0];
    if (codes[0] == 0) ++both_succeeded;
    const std::set<std::string> seeds = seeds_in_manifest();
    for (int i = 0; i < 2 * round + 2; ++i) {
      ASSERT_TRUE(seeds.count("train.seed=" + std::to_string(i)))
          << "round " << round << ": job " << i << " was lost from sweep.json";
    }
    ASSERT_EQ(seeds.size(), static_cast<size_t>(2 * round + 2));
  }
  EXPECT_GT(both_succeeded, 0);  // the drivers did take turns, not only fail
}

// A job interrupted with a checkpoint reads "stopped", not "pending", and runs again like one.
TEST_F(SweepTest, AnInterruptedJobIsStopped) {
  const std::string out = (dir_ / "sweep").string();
  const SweepSpec spec = prepare_sweep_dir(
      load_sweep(sweep_file("stop", "grid: {train: {seed: [0, 1]}}\n"), Registry::global()), out);
  EXPECT_EQ(job_state(out, spec.jobs[0]), JobState::kPending);
  fs::create_directories(fs::path(job_run_dir(out, spec.jobs[0])) / "checkpoints");
  std::ofstream(fs::path(job_run_dir(out, spec.jobs[0])) / "checkpoints" / "latest.h5") << "x";
  EXPECT_EQ(job_state(out, spec.jobs[0]), JobState::kStopped);
  EXPECT_STREQ(job_state_name(JobState::kStopped), "stopped");
  EXPECT_EQ(job_state(out, spec.jobs[1]), JobState::kPending);
}

TEST_F(SweepTest, JobIndicesAreDecimalAndADoneJobSaysSo) {
  const std::string out = (dir_ / "sweep").string();
  const SweepSpec spec = prepare_sweep_dir(
      load_sweep(sweep_file("index", "grid: {train: {seed: [0, 1]}}\n"), Registry::global()), out);
  std::ofstream(fs::path(out) / "jobs" / (spec.jobs[0].name + ".done"));
  // Job names start with a zero-padded index; typed as printed it is decimal, not octal (8).
  EXPECT_EQ(wait_for(spawn({"sweep", "run-job", out, "--index", "010"}, dir_ / "ten.log")), 2);
  EXPECT_NE(slurp(dir_ / "ten.log").find("--index: expected 0..1, got 10"), std::string::npos)
      << slurp(dir_ / "ten.log");
  EXPECT_EQ(wait_for(spawn({"sweep", "run-job", out, "--index", "000"}, dir_ / "done.log")), 0);
  EXPECT_NE(slurp(dir_ / "done.log").find("job 000_seed=0 is done already"), std::string::npos)
      << slurp(dir_ / "done.log");
}

TEST_F(SweepTest, LocalBackendRunsResumesAndSkipsFinishedJobs) {
  const std::string file = sweep_file("local",
                                      "overrides: {train: {steps: 1500, log_every: 50, "
                                      "checkpoint_every: 100}, eval: {samples: 200}}\n"
                                      "grid: {train: {seed: [0, 1]}}\n");
  const std::string out = (dir_ / "sweep").string();
  // Ctrl-C while the first job trains: it checkpoints, the sweep stops with 130, resumable.
  const pid_t pid = spawn({"sweep", file, "--jobs", "1", "--out", out}, dir_ / "first.log");
  const fs::path first_run = fs::path(out) / "runs" / "000_seed=0" / "checkpoints" / "latest.h5";
  // Up to 2 minutes: on a loaded machine (CI's other tests beside it) the first 100 steps can
  // take far longer than their usual few seconds.
  for (int i = 0; i < 2400 && !fs::exists(first_run); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_TRUE(fs::exists(first_run)) << slurp(dir_ / "first.log");
  ::kill(pid, SIGINT);
  EXPECT_EQ(wait_for(pid), 130) << slurp(dir_ / "first.log");
  const SweepSpec spec = read_sweep_dir(out);
  EXPECT_EQ(job_state(out, spec.jobs[0]), JobState::kStopped);  // it has a checkpoint
  EXPECT_EQ(job_state(out, spec.jobs[1]), JobState::kPending);
  EXPECT_NE(slurp(fs::path(out) / "logs" / "000_seed=0.log").find("stopped at step"),
            std::string::npos);

  // Taken up again: both jobs finish, the first one from its checkpoint.
  EXPECT_EQ(wait_for(spawn({"sweep", out, "--jobs", "2"}, dir_ / "second.log")), 0)
      << slurp(dir_ / "second.log");
  for (const SweepJob& job : spec.jobs) {
    EXPECT_EQ(job_state(out, job), JobState::kDone) << job.name;
    EXPECT_TRUE(fs::exists(fs::path(job_run_dir(out, job)) / "eval.json")) << job.name;
  }
  // A third run has nothing to do and touches no finished job.
  const auto stamp = fs::last_write_time(fs::path(out) / "jobs" / "000_seed=0.done");
  EXPECT_EQ(wait_for(spawn({"sweep", file, "--out", out}, dir_ / "third.log")), 0);
  EXPECT_NE(slurp(dir_ / "third.log").find("2 done, 0 to run"), std::string::npos)
      << slurp(dir_ / "third.log");
  EXPECT_EQ(fs::last_write_time(fs::path(out) / "jobs" / "000_seed=0.done"), stamp);
  // status lists every job.
  EXPECT_EQ(wait_for(spawn({"sweep", "status", out}, dir_ / "status.log")), 0);
  EXPECT_NE(slurp(dir_ / "status.log").find("2 jobs: 2 done"), std::string::npos)
      << slurp(dir_ / "status.log");
}

// A grid from the command line over an experiment (a multirun) is a sweep file made in memory:
// --dry-run lists its jobs and writes nothing; a run writes the sweep directory a sweep file
// with the same grid would (the same jobs, overrides and config hashes), which `efflow sweep
// DIR` and the same command take up again.
TEST_F(SweepTest, AGridFromTheCommandLineIsASweepOfTheExperiment) {
  const std::string out = (dir_ / "grid").string();
  ASSERT_EQ(wait_for(spawn({"sweep", "--grid", "policy.objective.type=cfm,fabo", "train.seed=0,1",
                            kToyCfm, "--out", out, "--dry-run"},
                           dir_ / "dry.log")),
            0)
      << slurp(dir_ / "dry.log");
  const std::string dry = slurp(dir_ / "dry.log");
  EXPECT_NE(dry.find("sweep toy_cfm_grid: 4 jobs, each validated"), std::string::npos) << dry;
  EXPECT_NE(dry.find("003_objective=fabo_seed=1: policy.objective.type=fabo train.seed=1"),
            std::string::npos)
      << dry;
  EXPECT_FALSE(fs::exists(out));
  // Malformed axes are one line naming them, exit code 2.
  EXPECT_EQ(wait_for(spawn({"sweep", "--grid", "train.seed=0,,1", kToyCfm}, dir_ / "bad.log")), 2);
  EXPECT_NE(slurp(dir_ / "bad.log").find("--grid: 'train.seed=0,,1': an empty value"),
            std::string::npos)
      << slurp(dir_ / "bad.log");
  EXPECT_EQ(wait_for(spawn({"sweep", "--grid", "train.seed=0,1"}, dir_ / "none.log")), 2);

  const std::vector<std::string> grid = {
      "sweep", "--grid", "train.seed=0,1", "train.steps=20", "eval.samples=200", kToyCfm,
      "--out", out};
  ASSERT_EQ(wait_for(spawn(grid, dir_ / "run.log")), 0) << slurp(dir_ / "run.log");
  const SweepSpec written = read_sweep_dir(out);
  const SweepSpec from_file = load_sweep(
      sweep_file("same", "grid: {train: {seed: [0, 1], steps: [20]}, eval: {samples: [200]}}\n"),
      Registry::global());
  ASSERT_EQ(written.jobs.size(), 2u);
  ASSERT_EQ(from_file.jobs.size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(written.jobs[i].name, from_file.jobs[i].name);
    EXPECT_EQ(written.jobs[i].overrides, from_file.jobs[i].overrides);
    EXPECT_EQ(written.jobs[i].config_hash, from_file.jobs[i].config_hash);
    EXPECT_EQ(job_state(out, written.jobs[i]), JobState::kDone) << written.jobs[i].name;
  }
  EXPECT_EQ(written.experiment, kToyCfm);
  EXPECT_NE(slurp(fs::path(out) / "sweep.yaml").find("grid:"), std::string::npos);
  EXPECT_EQ(wait_for(spawn(grid, dir_ / "again.log")), 0) << slurp(dir_ / "again.log");
  EXPECT_NE(slurp(dir_ / "again.log").find("2 done, 0 to run"), std::string::npos)
      << slurp(dir_ / "again.log");
}

TEST_F(SweepTest, AFailedJobStaysFailedUntilRetried) {
  // lr 1e30 diverges at once: a run-time failure that validation cannot see.
  const std::string file = sweep_file("failing",
                                      "overrides: {train: {steps: 30}, eval: {samples: 200}}\n"
                                      "grid: {train: {lr: [1.0e-3, 1.0e30]}}\n");
  const std::string out = (dir_ / "sweep").string();
  EXPECT_EQ(wait_for(spawn({"sweep", file, "--jobs", "2", "--out", out}, dir_ / "run.log")), 1);
  const SweepSpec spec = read_sweep_dir(out);
  EXPECT_EQ(job_state(out, spec.jobs[0]), JobState::kDone);
  ASSERT_EQ(job_state(out, spec.jobs[1]), JobState::kFailed);
  EXPECT_NE(job_last_log_line(out, spec.jobs[1]).find("diverged"), std::string::npos)
      << job_last_log_line(out, spec.jobs[1]);
  EXPECT_EQ(wait_for(spawn({"sweep", "status", out}, dir_ / "status.log")), 0);
  EXPECT_NE(
      slurp(dir_ / "status.log").find("failed   001_lr=1.0e30  | efflow: error: training diverged"),
      std::string::npos)
      << slurp(dir_ / "status.log");
  // A plain rerun leaves it failed; --retry-failed runs it again (and it fails again).
  EXPECT_EQ(wait_for(spawn({"sweep", out}, dir_ / "rerun.log")), 1);
  EXPECT_NE(slurp(dir_ / "rerun.log").find("0 to run"), std::string::npos);
  // efflow's own --threads sets each job's threads.
  EXPECT_EQ(wait_for(spawn({"--threads", "3", "sweep", out, "--retry-failed"}, dir_ / "retry.log")),
            1);
  EXPECT_NE(slurp(dir_ / "retry.log").find("1 failed jobs will run again"), std::string::npos)
      << slurp(dir_ / "retry.log");
  EXPECT_NE(slurp(dir_ / "retry.log").find("1 to run on 1 workers x 3 threads"), std::string::npos)
      << slurp(dir_ / "retry.log");
}

bool slurm_up() {
  return std::system("sinfo -h -o %T 2>/dev/null | grep -qE 'idle|mixed|alloc'") == 0;
}

#define EFFLOW_REQUIRE_SLURM()                                                       \
  do {                                                                               \
    if (!slurm_up()) {                                                               \
      if (std::getenv("EFFLOW_REQUIRE_SLURM")) FAIL() << "no Slurm cluster answers"; \
      GTEST_SKIP() << "no Slurm cluster is up (bash scripts/local-slurm.sh up)";     \
    }                                                                                \
  } while (0)

// What `command` prints, for a failure message.
std::string command_output(const std::string& command) {
  std::string text;
  if (FILE* pipe = popen(command.c_str(), "r")) {
    char buffer[4096];
    for (size_t n; (n = fread(buffer, 1, sizeof buffer, pipe)) > 0;) text.append(buffer, n);
    pclose(pipe);
  }
  return text;
}

// Waits up to `seconds` for `done()`.
bool wait_until(const std::function<bool()>& done, int seconds) {
  for (int i = 0; i < seconds * 4; ++i) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(250));
  }
  return done();
}

bool all_done(const std::string& out) {
  const SweepSpec spec = read_sweep_dir(out);
  return std::all_of(spec.jobs.begin(), spec.jobs.end(),
                     [&](const SweepJob& j) { return job_state(out, j) == JobState::kDone; });
}

// The array's job id from efflow sweep's "submitted Slurm job array N: ...".
std::string array_id(const std::string& log) {
  const std::string text = slurp(log), prefix = "submitted Slurm job array ";
  const size_t at = text.find(prefix);
  if (at == std::string::npos) return "";
  return text.substr(at + prefix.size(), text.find(':', at) - at - prefix.size());
}

TEST_F(SweepTest, SlurmBackendRunsEveryJobAsAnArrayTask) {
  EFFLOW_REQUIRE_SLURM();
  const std::string file =
      slurm_sweep_file("slurm_small",
                       "overrides: {train: {steps: 100}, eval: {samples: 200}}\n"
                       "grid: {policy: {objective: {type: [cfm, fabo]}}, train: {seed: [0, 1]}}\n"
                       "resources: {threads: 1, memory_mb: 1000, time_min: 5}\n");
  const std::string out = (dir_ / "sweep").string();
  const fs::path log = dir_ / "submit.log";
  ASSERT_EQ(wait_for(spawn({"sweep", file, "--backend", "slurm", "--out", out}, log)), 0)
      << slurp(log);
  const std::string id = array_id(log);
  ASSERT_FALSE(id.empty()) << slurp(log);
  EXPECT_TRUE(wait_until([&] { return all_done(out); }, 300)) << slurp(log);
  for (const SweepJob& job : read_sweep_dir(out).jobs) {
    EXPECT_TRUE(fs::exists(fs::path(job_run_dir(out, job)) / "eval.json")) << job.name;
    EXPECT_TRUE(fs::exists(fs::path(out) / "logs" /
                           ("slurm_" + id + "_" + std::to_string(job.index) + ".log")))
        << job.name;
  }
  // Nothing is left to submit, and the report covers all four jobs.
  EXPECT_EQ(wait_for(spawn({"sweep", out, "--backend", "slurm"}, dir_ / "again.log")), 0);
  EXPECT_NE(slurp(dir_ / "again.log").find("no pending jobs"), std::string::npos);
  ASSERT_EQ(wait_for(spawn({"report", out}, dir_ / "report.log")), 0) << slurp(dir_ / "report.log");
  const std::string report = slurp(fs::path(out) / "report" / "report.md");
  EXPECT_NE(report.find("4 jobs: 4 done"), std::string::npos) << report;
  EXPECT_NE(report.find("| objective=fabo |"), std::string::npos) << report;
  EXPECT_TRUE(fs::exists(fs::path(out) / "report" / "toy_sw_vs_nfe.png"));
}

TEST_F(SweepTest, SlurmTaskStoppedBySigtermCheckpointsRequeuesAndFinishes) {
  EFFLOW_REQUIRE_SLURM();
  const std::string file = slurm_sweep_file(
      "slurm_requeue",
      "overrides: {train: {steps: 12000, checkpoint_every: 200}, eval: {samples: 200}}\n"
      "grid: {train: {seed: [0]}}\n"
      "resources: {threads: 1, memory_mb: 1000, time_min: 10}\n");
  const std::string out = (dir_ / "sweep").string();
  const fs::path log = dir_ / "submit.log";
  ASSERT_EQ(wait_for(spawn({"sweep", file, "--backend", "slurm", "--out", out}, log)), 0)
      << slurp(log);
  const std::string task = array_id(log) + "_0";
  const SweepJob job = read_sweep_dir(out).jobs[0];
  const fs::path latest = fs::path(job_run_dir(out, job)) / "checkpoints" / "latest.h5";
  ASSERT_TRUE(wait_until([&] { return fs::exists(latest); }, 120));
  // What Slurm sends before the time limit (sbatch --signal=B:TERM@120), sent now.
  ASSERT_EQ(std::system(("scancel --signal=TERM --batch " + task).c_str()), 0);
  const fs::path job_log = job_log_path(out, job);
  ASSERT_TRUE(wait_until(
      [&] { return slurp(job_log).find("scontrol requeue " + task) != std::string::npos; }, 60))
      << slurp(job_log);
  // Slurm holds a requeued job for cred_expire seconds (30 in scripts/local-slurm.sh) before it
  // may start again. The hold is not skipped: a job started sooner fails to launch on its
  // revoked credential and ends with exit 1.
  const std::string show = "scontrol show job " + task + " 2>&1";
  EXPECT_TRUE(wait_until([&] { return all_done(out); }, 240)) << slurp(job_log) << "\n"
                                                              << command_output(show);
  const std::string text = slurp(job_log);
  EXPECT_NE(text.find("stopped at step"), std::string::npos) << text;
  EXPECT_NE(text.find("12000 steps"), std::string::npos) << text;
}

}  // namespace
}  // namespace efflow
