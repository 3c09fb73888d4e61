// efflow report on a sweep directory, and on plain run directories, whose runs' metrics are
// written here by hand, so that every figure of the report can be checked against hand
// arithmetic: max over evaluations, mean of the last 3, epochs to half the maximum, mean +- std
// over seeds, an incomplete cell marked as such, the method x task table, the time to a success
// threshold (a resumed run's clocks added up), loss milestones, the CSV rows and the PNG figures.
#include "efflow/lab/report.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "efflow/base/error.h"
#include "efflow/lab/plot.h"
#include "efflow/lab/sweep.h"
#include "efflow/train/experiment.h"

namespace efflow {
namespace {

namespace fs = std::filesystem;

std::string slurp(const fs::path& path) {
  std::stringstream s;
  s << std::ifstream(path).rdbuf();
  return s.str();
}

class ReportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("efflow_report_test_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    std::ofstream(dir_ / "sweep_file.yaml") << "# stands in for the sweep file\n";
  }
  void TearDown() override { fs::remove_all(dir_); }

  // A finished run: success_nfe1 (and ddim_nfe10 = half of it) at steps 100, 200, ...,
  // epoch = step / 10, 2 ms per decision, and a velocity change of `velocity` / (i + 1) at
  // evaluation i when `velocity` > 0.
  void finish(const std::string& sweep, const SweepJob& job, const std::vector<double>& success,
              double velocity = 0) {
    const fs::path run = job_run_dir(sweep, job);
    fs::create_directories(run);
    std::ofstream m(run / "metrics.jsonl");
    for (size_t i = 0; i < success.size(); ++i) {
      const int step = 100 * static_cast<int>(i + 1);
      m << "{\"step\":" << step << ",\"epoch\":" << step / 10.0
        << ",\"loss\":0.1,\"elapsed_s\":" << 10 * (i + 1) << "}\n";
      m << "{\"step\":" << step << ",\"epoch\":" << step / 10.0
        << ",\"eval\":{\"success_nfe1\":" << success[i]
        << ",\"decision_ms_nfe1\":2.0,\"success_ddim_nfe10\":" << success[i] / 2
        << ",\"decision_ms_ddim_nfe10\":20.0},\"eval_s\":1.0";
      if (velocity > 0) m << ",\"velocity_change\":" << velocity / static_cast<double>(i + 1);
      m << "}\n";
    }
    std::ofstream(fs::path(sweep) / "jobs" / (job.name + ".done")) << "{}\n";
  }
  // A finished run evaluated at one label ("nfe1", "nfe100") with `ms` per decision.
  void finish_at(const std::string& sweep, const SweepJob& job, const std::string& label, double ms,
                 const std::vector<double>& success) {
    const fs::path run = job_run_dir(sweep, job);
    fs::create_directories(run);
    std::ofstream m(run / "metrics.jsonl");
    for (size_t i = 0; i < success.size(); ++i) {
      const int step = 100 * static_cast<int>(i + 1);
      m << "{\"step\":" << step << ",\"loss\":0.1,\"elapsed_s\":" << 10 * (i + 1) << "}\n"
        << "{\"step\":" << step << ",\"eval\":{\"success_" << label << "\":" << success[i]
        << ",\"decision_ms_" << label << "\":" << ms << "}}\n";
    }
    std::ofstream(fs::path(sweep) / "jobs" / (job.name + ".done")) << "{}\n";
  }
  fs::path dir_;
};

TEST_F(ReportTest, TablesAndFiguresFollowFromTheMetrics) {
  SweepSpec spec;
  spec.file = (dir_ / "sweep_file.yaml").string();
  spec.name = "hand";
  spec.experiment = "unused.yaml";
  int index = 0;
  for (const char* policy : {"a", "b"}) {
    for (const char* seed : {"0", "1"}) {
      SweepJob job;
      job.index = index++;
      job.name = "00" + std::to_string(job.index) + "_" + policy + "_" + seed;
      job.labels = {{"policy", policy}, {"task", "x"}, {"train.seed", seed}};
      spec.jobs.push_back(job);
    }
  }
  const std::string sweep = (dir_ / "sweep").string();
  spec = prepare_sweep_dir(spec, sweep);
  // max 0.6, last 3 0.5, half at 200; max 0.8, last 3 0.6, half at 300. Velocity change at the
  // last evaluation 0.2 and 0.4.
  finish(sweep, spec.jobs[0], {0.2, 0.5, 0.6, 0.4, 0.5}, 1.0);
  finish(sweep, spec.jobs[1], {0.0, 0.2, 0.4, 0.8, 0.6}, 2.0);
  finish(sweep, spec.jobs[2], {0.0, 0.0, 0.0});  // b, seed 0; seed 1 never ran
  // An `efflow eval` afterwards: its velocity change stands in for b's run, which did not
  // measure one in training, and not for a's, which did.
  std::ofstream(fs::path(job_run_dir(sweep, spec.jobs[0])) / "eval.json")
      << R"({"velocity_change": 9.0})";
  std::ofstream(fs::path(job_run_dir(sweep, spec.jobs[2])) / "eval.json")
      << R"({"velocity_change": 0.5})";
  std::ofstream(fs::path(job_run_dir(sweep, spec.jobs[0])) / "run.json")
      << R"({"threads": 1, "git_commit": "aaa", "resumes": [{"threads": 2, "from_step": 300,
             "git_commit": "bbb"}]})";

  const ReportSummary s = write_sweep_report(sweep, (dir_ / "report").string());
  EXPECT_EQ(s.cells, 2);
  EXPECT_EQ(s.incomplete_cells, 1);
  const std::string md = slurp(s.markdown);
  // a: max 0.7 +- 0.141, last 3 0.55 +- 0.071, epochs to half 25 +- 7.07; DDIM halves it. Its
  // seed 0 was resumed on another build, so its ms are marked as mixing builds.
  EXPECT_NE(
      md.find("| policy=a, task=x | NFE 1 | 0.70 ± 0.14 | 0.55 ± 0.07 | 2.0 ± 0.0 † | 25.0 ± 7.1 "
              "| 2/2 |"),
      std::string::npos)
      << md;
  EXPECT_NE(md.find("† from runs of more than one build (run.json's git_commit; here aaa, bbb)"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| policy=a, task=x | ddim NFE 10 | 0.35 ± 0.07 | "), std::string::npos) << md;
  // b: one seed of two, all zero: no epochs to half, marked incomplete.
  EXPECT_NE(md.find("| policy=b, task=x | NFE 1 | 0.00 | 0.00 | 2.0 | n/a | 1/2 (incomplete) |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("- policy=b, task=x: 1/2 (incomplete)"), std::string::npos) << md;
  // The sweep's cost: a's runs 46 s of training + 5 s of evaluation each, b's 28 + 3: 133 s.
  // a's seed 0 recorded 2 threads (1, then 2 on a resume), the others nothing (counted at 1):
  // 51 * 2 + 51 + 31 = 184 CPU-seconds.
  EXPECT_NE(md.find("Total over the 3 finished runs: 0.04 h of process wall time (training 0.03 "
                    "h, evaluation 0.00 h); 0.05 CPU-hours at the threads each run recorded in "
                    "its run.json (2 without one counted at 1 thread)."),
            std::string::npos)
      << md;
  // The method x task table, max over evaluations, with the incomplete cell starred.
  EXPECT_NE(md.find("| a | 0.70 ± 0.14 | 0.70 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| b | 0.00 * | 0.00 |"), std::string::npos) << md;
  EXPECT_NE(slurp(dir_ / "report" / "tables.tex").find("a & 0.70 ± 0.14 & 0.70"),
            std::string::npos);
  const std::string csv = slurp(dir_ / "report" / "results.csv");
  EXPECT_NE(csv.find("000_a_0,\"policy=a, task=x\",0,nfe1,0.6000,0.5000,2.000,20.00"),
            std::string::npos)
      << csv;
  // Success vs NFE, learning curves, success vs ms, and the velocity change of the cells.
  EXPECT_NE(md.find("policy=a 0.300 ± 0.141 (2 of 2 runs); policy=b 0.500 (1 of 1 runs)."),
            std::string::npos)
      << md;
  // Then the loss curves: the one term these runs logged.
  ASSERT_EQ(s.figures.size(), 5u);
  EXPECT_EQ(fs::path(s.figures[3]).filename(), "velocity_change_x.png");
  EXPECT_EQ(fs::path(s.figures[4]).filename(), "loss_loss_x.png");  // per task, as the others
  for (const std::string& f : s.figures) {
    EXPECT_GT(fs::file_size(f), 1000u) << f;
    EXPECT_NE(md.find(fs::path(f).filename().string()), std::string::npos) << f;
  }
}

// The 1-NFE against DDPM-100 table: ratio of ms per decision, both success rates, matched
// when the 1-NFE success is within 0.1 below the DDPM one.
TEST_F(ReportTest, OneNfeSpeedUpAgainstTheDdpmChain) {
  SweepSpec spec;
  spec.file = (dir_ / "sweep_file.yaml").string();
  spec.name = "speed";
  spec.experiment = "unused.yaml";
  for (const char* policy : {"flow", "slowflow", "diffusion", "failed_diffusion"}) {
    SweepJob job;
    job.index = static_cast<int>(spec.jobs.size());
    job.name = "00" + std::to_string(job.index) + "_" + policy;
    job.labels = {{"policy", policy}, {"task", "x"}};
    spec.jobs.push_back(job);
  }
  const std::string sweep = (dir_ / "sweep").string();
  spec = prepare_sweep_dir(spec, sweep);
  finish_at(sweep, spec.jobs[0], "nfe1", 2.0, {0.3, 0.6});
  finish_at(sweep, spec.jobs[1], "nfe1", 4.0, {0.1, 0.4});
  finish_at(sweep, spec.jobs[2], "nfe100", 100.0, {0.5, 0.65});
  finish_at(sweep, spec.jobs[3], "nfe100", 80.0, {0.0, 0.0});
  // flow and failed_diffusion ran on one build, diffusion on another; slowflow has no record.
  for (const auto& [job, build] : {std::pair{0, "aaa"}, {2, "bbb"}, {3, "aaa"}}) {
    std::ofstream(fs::path(job_run_dir(sweep, spec.jobs[job])) / "run.json")
        << R"({"threads": 1, "git_commit": ")" << build << R"("})";
  }
  const std::string md = slurp(write_sweep_report(sweep, (dir_ / "report").string()).markdown);
  EXPECT_NE(md.find("| x | flow | 0.60 | 2.0 | diffusion | 0.65 | 100.0 | 50.0x † | yes |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| x | slowflow | 0.40 | 4.0 | diffusion | 0.65 | 100.0 | 25.0x | no |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| x | flow | 0.60 | 2.0 | failed_diffusion | 0.00 | 80.0 | 40.0x | n/a |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("† from runs of more than one build (run.json's git_commit; here aaa, bbb)"),
            std::string::npos)
      << md;
}

// Bars that span decades (a DDPM chain's velocity change beside the flows') on a log axis; a
// non-positive bar keeps the axis linear rather than failing.
TEST_F(ReportTest, BarChartsOnALogAxis) {
  for (const std::vector<double>& values :
       {std::vector<double>{0.4, 1.0, 415.0}, std::vector<double>{0.0, 1.0, 415.0}}) {
    const fs::path png = dir_ / ("bars_" + std::to_string(values[0]) + ".png");
    Figure f("bars", "", "value");
    f.bars({"a", "b", "c"}, values, {0.1, 0.0, 2.0}).log_y();
    f.write(png.string());
    EXPECT_GT(fs::file_size(png), 1000u);
  }
}

// A plain run directory: config.yaml with the seed and batch size, and per evaluation i (step
// 100 (i + 1)) a loss line (data term `data[i]`, elapsed 10 (i + 1) s from `clock_from`) and an
// evaluation at NFE 1 taking 1 s. `restart_at` > 0: the process was killed and resumed before
// evaluation `restart_at`, so elapsed_s starts again from 0 there.
fs::path write_run(const fs::path& dir, int seed, int batch, const std::vector<double>& success,
                   const std::vector<double>& data, size_t restart_at = 0) {
  fs::create_directories(dir);
  std::ofstream(dir / "config.yaml") << "train:\n  steps: " << 100 * success.size()
                                     << "\n  seed: " << seed << "\n  batch_size: " << batch
                                     << "\n  lr: 1e-3\npolicy:\n  velocity_field: {type: "
                                        "unet1d, down_dims: [16, 32]}\n";
  std::ofstream m(dir / "metrics.jsonl");
  size_t since = 0;
  for (size_t i = 0; i < success.size(); ++i) {
    if (restart_at > 0 && i == restart_at) since = i;
    const int step = 100 * static_cast<int>(i + 1);
    m << "{\"step\":" << step << ",\"epoch\":" << step / 10.0
      << ",\"loss\":0.1,\"data\":" << data[i] << ",\"elapsed_s\":" << 10 * (i + 1 - since) << "}\n";
    m << "{\"step\":" << step << ",\"epoch\":" << step / 10.0
      << ",\"eval\":{\"success_nfe1\":" << success[i]
      << ",\"decision_ms_nfe1\":2.0},\"eval_s\":1.0}\n";
  }
  return dir;
}

// A run whose config.yaml was written before config.yaml listed the defaults (toy_fabo as
// composed) is one cell with a later run of the same setting (its config resolved).
TEST_F(ReportTest, RunsWithAndWithoutTheirDefaultsListedGroupTogether) {
  const std::vector<double> data = {0.3, 0.2};
  const fs::path old_run = write_run(dir_ / "old", 0, 64, {0.5, 0.9}, data);
  const fs::path new_run = write_run(dir_ / "new", 1, 64, {0.4, 0.8}, data);
  const std::string experiment =
      std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/toy_fabo.yaml";
  const Config old_config = Config::load(experiment, {"train.seed=0"});
  const Config new_config =
      resolved_experiment_config(Config::load(experiment, {"train.seed=1"}), Registry::global());
  ASSERT_EQ(old_config.find("policy.objective.lambda_scale"), nullptr);
  old_config.save((old_run / "config.yaml").string());
  new_config.save((new_run / "config.yaml").string());
  const ReportSummary s = write_runs_report({old_run.string(), new_run.string()},
                                            (dir_ / "report").string(), ReportOptions());
  EXPECT_EQ(s.cells, 1) << slurp(s.markdown);
}

// Runs are grouped by config without the seed and named by the key that differs; the time to
// the threshold is the first evaluation at it, the wall time includes the evaluations and adds
// up a resumed run's clocks.
TEST_F(ReportTest, RunDirectoriesGroupedByConfigWithTimeToThreshold) {
  const std::vector<double> data = {0.3, 0.2, 0.1, 0.05};
  // batch 64: seed 0 reaches 0.9 at step 200: 20 s on the clock at its loss line and its own
  // evaluation's 1 s, 21 s; seed 1 was resumed before its third evaluation and reaches 0.9
  // there: the first segment's 20 s, 10 s of the second and 1 s, 31 s.
  const std::string a0 = write_run(dir_ / "a0", 0, 64, {0.5, 0.9, 0.7, 1.0}, data).string();
  const std::string a1 = write_run(dir_ / "a1", 1, 64, {0.0, 0.5, 0.9, 0.8}, data, 2).string();
  // batch 32: never reaches 0.9; its data term never falls below 0.08.
  const std::string b0 =
      write_run(dir_ / "b0", 0, 32, {0.2, 0.4, 0.6, 0.8}, {0.3, 0.2, 0.1, 0.09}).string();
  ReportOptions options;
  options.loss_below = {{"data", 0.08}};
  const ReportSummary s = write_runs_report({a0, a1, b0}, (dir_ / "report").string(), options);
  EXPECT_EQ(s.cells, 2);
  EXPECT_EQ(s.incomplete_cells, 0);
  const std::string md = slurp(s.markdown);
  EXPECT_NE(md.find("| " + a1 + " | batch_size=64 | 1 | 400 / 400 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| batch_size=64 | NFE 1 | 0.95 ± 0.07 | 0.80 ± 0.09 | "), std::string::npos)
      << md;
  // Steps 200 and 300, epochs 20 and 30, minutes 21/60 and 31/60.
  EXPECT_NE(md.find("| batch_size=64 | NFE 1 | 2/2 | 250 ± 71 | 25.0 ± 7.1 | 0.4 ± 0.1 |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| batch_size=32 | NFE 1 | 0/1 | n/a | n/a | n/a |"), std::string::npos) << md;
  EXPECT_NE(md.find("| batch_size=64 | data < 0.08 | 2/2 | 400 ± 0 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| batch_size=32 | data < 0.08 | 0/1 | n/a |"), std::string::npos) << md;
  // Training seconds: the clocks without the evaluations inside them, added over segments.
  const std::string csv = slurp(dir_ / "report" / "results.csv");
  EXPECT_NE(csv.find(a1 + ",\"batch_size=64\",1,nfe1,0.9000,0.7333,2.000,20.00,,38.0,0.9,"
                          "300,0.52\n"),
            std::string::npos)
      << csv;
  EXPECT_NE(csv.find(a0 + ",\"batch_size=64\",0,nfe1,1.0000,0.8667,2.000,10.00,,37.0,0.9,"
                          "200,0.35\n"),
            std::string::npos)
      << csv;

  // Leaving the batch size out of the grouping makes one cell of all three.
  options.ignore_keys = {"train.batch_size"};
  const std::string merged =
      slurp(write_runs_report({a0, a1, b0}, (dir_ / "merged").string(), options).markdown);
  EXPECT_NE(merged.find("| all | NFE 1 | 2/3 | 250 ± 71 |"), std::string::npos) << merged;
}

// The one-step diagnostics lines of metrics.jsonl: the last measurement's table, mean +- std
// over seeds, and the two curves; runs without them get no such section.
TEST_F(ReportTest, OneStepDiagnosticsTableAndCurves) {
  auto with_diagnostics = [&](const std::string& name, int seed, double bias) {
    const fs::path run = write_run(dir_ / name, seed, 64, {0.5, 0.9}, {0.3, 0.2});
    std::ofstream m(run / "metrics.jsonl", std::ios::app);
    for (int step : {100, 200}) {
      const double scale = step == 200 ? 1.0 : 2.0;
      m << "{\"step\":" << step << ",\"epoch\":" << step / 10.0 << ",\"diagnostics\":{\"t\":{"
        << "\"0.01\":{\"bias\":" << scale * bias << ",\"variance\":0.002},\"0.5\":{\"bias\":0.1,"
        << "\"variance\":0.001}},\"nfe\":{\"1\":{\"error\":" << scale * (bias + 0.01)
        << ",\"spread\":0.004,\"gripper_error\":0.25},\"3\":{\"error\":0.02,\"spread\":0.003,"
        << "\"gripper_error\":0.125}}}}\n";
    }
    return run.string();
  };
  const std::string a = with_diagnostics("d0", 0, 0.03), b = with_diagnostics("d1", 1, 0.05);
  const ReportSummary s = write_runs_report({a, b}, (dir_ / "report").string());
  const std::string md = slurp(s.markdown);
  // t0 = 0.01: bias 0.03 and 0.05 -> 0.0400 +- 0.0141; NFE 1 error 0.04 and 0.06.
  EXPECT_NE(md.find("| all | 0.0400 ± 0.0141 | 0.0020 ± 0.0000 | 0.0500 ± 0.0141 (0.0040 ± "
                    "0.0000) | 0.2500 ± 0.0000 | 0.0200 ± 0.0000 (0.0030 ± 0.0000) | 0.1250 ± "
                    "0.0000 | 2/2 |"),
            std::string::npos)
      << md;
  for (const char* figure : {"diagnostics_nfe_error.png", "diagnostics_bias.png"}) {
    EXPECT_TRUE(fs::exists(dir_ / "report" / figure)) << figure;
  }
  const std::string plain = write_run(dir_ / "plain", 0, 64, {0.5}, {0.3}).string();
  const std::string without =
      slurp(write_runs_report({plain}, (dir_ / "plain_report").string()).markdown);
  EXPECT_EQ(without.find("One-step diagnostics"), std::string::npos) << without;
}

// Bad input leaves no report folder behind: a directory that is neither a run nor a sweep, a
// loss term no run logged.
TEST_F(ReportTest, RunDirectoriesBadInputNamesItAndWritesNothing) {
  const std::string run = write_run(dir_ / "run", 0, 64, {0.5}, {0.3}).string();
  const std::string out = (dir_ / "out").string();
  auto refused = [&](const std::vector<std::string>& dirs, const ReportOptions& options,
                     const std::string& expected) {
    try {
      write_runs_report(dirs, out, options);
      ADD_FAILURE() << "accepted";
    } catch (const UserError& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(out));
  };
  refused({run, (dir_ / "empty").string()}, {}, "'" + (dir_ / "empty").string() + "': not a run");
  fs::create_directories(dir_ / "sweep");
  std::ofstream(dir_ / "sweep" / "sweep.json") << "{}\n";
  refused({run, (dir_ / "sweep").string()}, {}, "': a sweep directory is reported on its own");
  // The same run twice, or by another path, is not two seeds.
  refused({run, run}, {}, "'" + run + "': the same run as '" + run + "'");
  refused({run, run + "/."}, {}, "'" + run + "/.': the same run as '" + run + "'");
  ReportOptions options;
  options.loss_below = {{"acceleration", 0.1}};
  refused({run}, options, "no run logged a loss term 'acceleration' (logged: data, loss)");
  // A line that is not JSON is named by file and line, unless it is the last one and has no
  // newline yet (a running trainer writing it): that one waits for the next report.
  const fs::path broken = write_run(dir_ / "broken", 0, 64, {0.5, 0.6}, {0.3, 0.2});
  std::ofstream(broken / "metrics.jsonl", std::ios::app) << R"({"step":300,"lo)";
  const std::string partial =
      slurp(write_runs_report({broken.string()}, (dir_ / "partial").string()).markdown);
  EXPECT_NE(partial.find("| " + broken.string() + " | all | 0 | 200 / 200 |"), std::string::npos)
      << partial;
  std::ofstream(broken / "metrics.jsonl", std::ios::app) << "\n";
  refused({broken.string()}, {}, (broken / "metrics.jsonl").string() + ":5: not a JSON line");
  // JSON that efflow did not write: a line without a step, a string where a number belongs, a
  // label that is not nfeN, a step past any run: each named by file and line, never "internal
  // error" or a wrapped number.
  int case_number = 0;
  for (const std::string& line :
       {std::string(R"({"loss": 0.1})"), std::string(R"({"step": 10, "loss": "low"})"),
        std::string(R"({"step": 10, "eval": {"success_nfeX": 0.5}})"),
        std::string(R"({"step": 1e30, "loss": 0.1})"),
        std::string(R"({"step": 10, "eval": {"success_nfe1": "half"}})"), std::string("[1, 2]"),
        // Diagnostics lines missing a key (the fuzzer's heap-use-after-free, fuzz_metrics), or
        // with a time or NFE that is no number.
        std::string(R"({"step": 10, "diagnostics": {"t": {"0.1": {"bias": 0.1}}, "nfe": {}}})"),
        std::string(R"({"step": 10, "diagnostics": {"t": {"0.1": {"bias": 0.1, "variance": 1}}}})"),
        std::string(R"({"step": 10, "diagnostics": {"nfe": {"1": {"error": 0.5}}}})"),
        std::string(R"({"step": 10, "diagnostics": {"t": {"nan": {"bias": 0, "variance": 0}}, )"
                    R"("nfe": {}}})"),
        std::string(R"({"step": 10, "diagnostics": {"nfe": {"1.5": {"error": 0, "spread": 0}}}})"),
        // A number beyond double: the parser's out_of_range (fuzz_metrics).
        std::string(R"({"step": 10, "loss": 1e400})")}) {
    const fs::path bad =
        write_run(dir_ / ("bad" + std::to_string(++case_number)), 0, 64, {0.5}, {0.3});
    std::ofstream(bad / "metrics.jsonl", std::ios::app) << line << "\n";
    refused({bad.string()}, {}, (bad / "metrics.jsonl").string() + ":3: ");
  }
  // eval.json: truncated, null, a folder.
  for (const std::string& text : {std::string(R"({"nfe": [1)"), std::string("null")}) {
    const fs::path bad =
        write_run(dir_ / ("bad_eval" + std::to_string(++case_number)), 0, 64, {0.5}, {0.3});
    std::ofstream(bad / "eval.json") << text;
    refused({bad.string()}, {}, (bad / "eval.json").string() + ": ");
  }
  const fs::path folder = write_run(dir_ / "eval_folder", 0, 64, {0.5}, {0.3});
  fs::create_directories(folder / "eval.json");
  refused({folder.string()}, {}, (folder / "eval.json").string() + ": not a file");
}

// Plain toy runs that nobody evaluated yet: no empty success figures or tables, but one loss
// figure per logged term, a term on a line of its own (a validation loss) included; runs of
// two experiments whose configs differ in many keys are named by their experiments.
TEST_F(ReportTest, UnevaluatedRunsGetLossCurvesOfEveryTermAndShortCellNames) {
  auto toy_run = [&](const std::string& name, const std::string& objective, int seed) {
    const fs::path run = dir_ / (name + std::to_string(seed));
    fs::create_directories(run);
    std::ofstream(run / "config.yaml")
        << "name: " << name << "\ntrain: {seed: " << seed
        << ", steps: 300}\npolicy:\n  objective: {type: " << objective
        << ", lambda_scale_of_a_long_name: " << seed * 0 + (objective == "fabo" ? 1 : 0)
        << "}\n  sampler: {type: euler, a_long_sampler_parameter: " << objective.size() << "}\n";
    std::ofstream m(run / "metrics.jsonl");
    for (int step : {100, 200, 300}) {
      m << "{\"step\":" << step << ",\"loss\":" << 1.0 / step << ",\"data\":" << 2.0 / step
        << ",\"bias\":" << -0.5 + seed << ",\"lr\":0.001,\"elapsed_s\":" << step << "}\n";
      m << "{\"step\":" << step << ",\"val_loss\":" << 1.5 / step << "}\n";
    }
    return run.string();
  };
  const ReportSummary s = write_runs_report(
      {toy_run("toy_a", "cfm", 0), toy_run("toy_a", "cfm", 1), toy_run("toy_b", "fabo", 0)},
      (dir_ / "report").string());
  const std::string md = slurp(s.markdown);
  EXPECT_EQ(md.find("Success in simulation"), std::string::npos) << md;
  EXPECT_EQ(md.find("success_vs_nfe"), std::string::npos) << md;
  EXPECT_NE(md.find("No evaluations yet"), std::string::npos) << md;
  std::vector<std::string> files;
  for (const std::string& f : s.figures) files.push_back(fs::path(f).filename().string());
  EXPECT_EQ(files, (std::vector<std::string>{"loss_loss.png", "loss_bias.png", "loss_data.png",
                                             "loss_val_loss.png"}));
  for (const std::string& f : s.figures) EXPECT_GT(fs::file_size(f), 1000u) << f;
  // Named by the experiment; the keys that differ listed once.
  EXPECT_NE(md.find("| " + (dir_ / "toy_a1").string() + " | toy_a | 1 | 300 / 300 |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| toy_b | name=toy_b, lambda_scale_of_a_long_name=1, objective=fabo, "
                    "a_long_sampler_parameter=4 |"),
            std::string::npos)
      << md;
  // A term that is not positive everywhere stays on a linear axis.
  Figure bias("bias", "step", "bias");
  bias.log_y().add({"a", {1, 2}, {-0.5, 0.5}, {}, {}, true, {}});
  EXPECT_FALSE(bias.y_is_log());
  Figure loss("loss", "step", "loss");
  loss.log_y().add({"a", {1, 2}, {0.5, 0.01}, {}, {}, true, {}});
  EXPECT_TRUE(loss.y_is_log());

  // report.html: the same tables and figures, every link relative to the report folder.
  const std::string html = slurp(s.html);
  EXPECT_EQ(fs::path(s.html).filename(), "report.html");
  EXPECT_NE(html.find("<h1>Report of 3 training runs</h1>"), std::string::npos) << html;
  EXPECT_NE(html.find("<td>toy_b</td>"), std::string::npos) << html;
  for (const std::string& f : files) {
    EXPECT_NE(html.find("<img src=\"" + f + "\""), std::string::npos) << f;
  }
  for (const std::string attribute : {"src=\"", "href=\""}) {
    for (size_t at = html.find(attribute); at != std::string::npos;
         at = html.find(attribute, at + 1)) {
      const std::string link = html.substr(at + attribute.size(), 40);
      EXPECT_NE(link[0], '/') << link;
      EXPECT_EQ(link.find("://"), std::string::npos) << link;
    }
  }
  EXPECT_TRUE(fs::exists(dir_ / "report" / "results.csv"));
}

// Log axes get labels inside a decade too; legend entries are cut, never run off the image.
TEST(PlotTest, LogTicksAndShortLabels) {
  EXPECT_EQ(log_axis_ticks(1, 1000), (std::vector<double>{1, 10, 100, 1000}));
  EXPECT_EQ(log_axis_ticks(1, 10), (std::vector<double>{1, 2, 5, 10}));
  const std::vector<double> inside = log_axis_ticks(0.35, 0.95);
  EXPECT_EQ(inside, (std::vector<double>{0.4, 0.5, 0.6, 0.7, 0.8, 0.9}));
  EXPECT_TRUE(log_axis_ticks(0, 1).empty());
  EXPECT_EQ(shorten_label("policy=noacc", 20), "policy=noacc");
  EXPECT_EQ(shorten_label("policy=noacc", 9), "policy...");
  EXPECT_EQ(shorten_label("±±±±±±", 5), "±±...");
}

// A done job whose run folder was deleted is not "done" with nothing in it: the report names
// the missing folder and writes nothing.
TEST_F(ReportTest, ADoneJobWhoseRunFolderIsGoneIsNamedMissing) {
  SweepSpec spec;
  spec.file = (dir_ / "sweep_file.yaml").string();
  spec.name = "gone";
  spec.experiment = "unused.yaml";
  for (int i = 0; i < 2; ++i) {
    SweepJob job;
    job.index = i;
    job.name = "00" + std::to_string(i) + "_seed=" + std::to_string(i);
    job.labels = {{"train.seed", std::to_string(i)}};
    spec.jobs.push_back(job);
  }
  const std::string sweep = (dir_ / "sweep").string();
  spec = prepare_sweep_dir(spec, sweep);
  finish(sweep, spec.jobs[0], {0.5, 0.6});
  finish(sweep, spec.jobs[1], {0.4, 0.7});
  EXPECT_NO_THROW(write_sweep_report(sweep, (dir_ / "whole").string()));
  fs::remove_all(job_run_dir(sweep, spec.jobs[1]));
  const std::string out = (dir_ / "out").string();
  try {
    write_sweep_report(sweep, out);
    ADD_FAILURE() << "reported a job without its run as done";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("'" + job_run_dir(sweep, spec.jobs[1]) +
                                         "': the run of job 001_seed=1 is missing"),
              std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(fs::exists(out));
}

TEST_F(ReportTest, NotASweepDirectoryIsRefusedNamingIt) {
  try {
    write_sweep_report((dir_ / "nothing").string(), (dir_ / "out").string());
    ADD_FAILURE() << "accepted";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("nothing"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace efflow
