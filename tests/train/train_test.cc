// End to end on a toy task: train a few steps, find the run directory's files, evaluate, and
// reject bad input before anything is written. Plus the candidate-selection rule.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>

#include "efflow/config/schema.h"
#include "efflow/policy/candidate_selection.h"
#include "efflow/sim/toy_task.h"
#include "efflow/train/evaluate.h"
#include "efflow/train/experiment.h"
#include "efflow/train/trainer.h"

namespace efflow {
namespace {

namespace fs = std::filesystem;

std::string experiment(const std::string& name) {
  return std::string(EFFLOW_SOURCE_DIR) + "/configs/experiments/" + name + ".yaml";
}

fs::path scratch(const std::string& name) {
  fs::path dir = fs::temp_directory_path() / ("efflow_train_test_" + name);
  fs::remove_all(dir);
  return dir;
}

TEST(Train, ToyFaboTrainsAndEvaluates) {
  const Config config = Config::load(
      experiment("toy_fabo"), {"train.steps=30", "train.log_every=10", "train.batch_size=64"});
  const Registry& registry = Registry::global();
  validate_experiment(config, registry);
  const fs::path dir = scratch("fabo");
  const TrainOutcome outcome = train_experiment(config, registry, dir.string());
  EXPECT_EQ(outcome.steps, 30);
  EXPECT_TRUE(std::isfinite(outcome.final_loss));
  for (const char* file : {"config.yaml", "metrics.jsonl", "checkpoints/final.h5"}) {
    EXPECT_TRUE(fs::exists(dir / file)) << file;
  }
  std::ifstream metrics(dir / "metrics.jsonl");
  int lines = 0;
  for (std::string line; std::getline(metrics, line); ++lines) {
    const auto j = nlohmann::json::parse(line);
    EXPECT_TRUE(j.contains("loss") && j.contains("acceleration") && j.contains("it_per_s"));
  }
  EXPECT_EQ(lines, 3);

  // The saved config repeats the run: it loads and validates on its own.
  validate_experiment(Config::load(run_config_path(dir.string())), registry);

  ToyEvalOptions options;
  options.nfe = {1, 3};
  options.samples = 200;
  options.projections = 16;
  const ToyEvalResult result = evaluate_toy_run(dir.string(), registry, options);
  ASSERT_EQ(result.sliced_wasserstein.size(), 2u);
  for (double sw : result.sliced_wasserstein) EXPECT_TRUE(sw > 0 && std::isfinite(sw));
  EXPECT_GT(result.velocity_change, 0);
  EXPECT_FALSE(result.equivariance_sw.has_value());  // unconditional task
  const auto j = nlohmann::json::parse(std::ifstream(dir / "eval.json"));
  EXPECT_EQ(j["task"], "toy_mixture");
  EXPECT_EQ(j["objective"], "fabo");
  EXPECT_EQ(j["nfe"], nlohmann::json({1, 3}));
  EXPECT_TRUE(j["equivariance_sw"].is_null());
  fs::remove_all(dir);
}

TEST(Train, RotatedTaskReportsEquivarianceAndHeldout) {
  const Config config = Config::load(experiment("toy_rotated_fabo_plain"),
                                     {"train.steps=5", "train.log_every=5", "train.batch_size=16"});
  const Registry& registry = Registry::global();
  const fs::path dir = scratch("rotated");
  train_experiment(config, registry, dir.string());
  ToyEvalOptions options;
  options.nfe = {1};
  options.samples = 64;
  options.projections = 8;
  options.conditions = 2;
  options.heldout = 2;
  options.equivariance_group = 4;
  const ToyEvalResult result = evaluate_toy_run(dir.string(), registry, options);
  ASSERT_TRUE(result.equivariance_sw.has_value());
  ASSERT_TRUE(result.heldout_sw.has_value());
  EXPECT_EQ(result.heldout_sw->size(), 1u);
  EXPECT_EQ(result.heldout_orbit_distance_deg.size(), 2u);
  EXPECT_EQ(result.heldout_group_order, 8);
  EXPECT_GT(result.parameters, 0);
  const auto j = nlohmann::json::parse(std::ifstream(dir / "eval.json"));
  EXPECT_EQ(j["heldout_orbit_distance_deg"].size(), 2u);
  fs::remove_all(dir);
}

// Angle of each row of a [N, 1, 2] unit-vector observation.
std::vector<double> angles_of(const TensorDict& observations) {
  const std::vector<double> v = observations.at("angle").to_vector();
  std::vector<double> out;
  for (size_t i = 0; i + 1 < v.size(); i += 2) out.push_back(std::atan2(v[i + 1], v[i]));
  return out;
}

TEST(ToyRotatedMixture, HeldOutAnglesAreAwayFromTheC8OrbitOfTrainingAngles) {
  const Config config = Config::load(experiment("toy_rotated_fabo_equi"));
  const auto task = create_plugin<ToyTask>(Registry::global(), config.at("task"));
  Rng rng(0);
  const std::vector<double> train = angles_of(task->evaluation_observations(4, rng));
  const std::vector<double> heldout = angles_of(task->heldout_observations(4, rng));
  const std::vector<double> reported = task->heldout_orbit_distance_rad(4);
  ASSERT_EQ(heldout.size(), 4u);
  ASSERT_EQ(reported.size(), 4u);
  ASSERT_EQ(task->heldout_group_order(), 8);
  const double pi = std::numbers::pi;
  for (size_t h = 0; h < heldout.size(); ++h) {
    // Brute force over every training angle and every element of C8.
    double nearest = 2 * pi;
    for (double a : train) {
      for (int k = 0; k < 8; ++k) {
        double d = std::fmod(std::abs(heldout[h] - (a + k * pi / 4)), 2 * pi);
        nearest = std::min(nearest, std::min(d, 2 * pi - d));
      }
    }
    EXPECT_NEAR(reported[h], nearest, 1e-5) << "held-out angle " << h;
    // The four training angles' residues mod 45 degrees leave a gap of 23.6 degrees.
    EXPECT_GT(nearest * 180 / pi, 10.0) << "held-out angle " << h;
  }
  // They still cover the circle (one per quadrant).
  for (size_t h = 1; h < heldout.size(); ++h) {
    EXPECT_NEAR(std::remainder(heldout[h] - heldout[0], pi / 2), 0.0, 1e-5);
    EXPECT_GT(std::abs(std::remainder(heldout[h] - heldout[0], 2 * pi)), 1.0);
  }
}

TEST(Train, BadConfigFailsBeforeAnythingIsWritten) {
  const Registry& registry = Registry::global();
  const fs::path dir = scratch("bad");
  try {
    const Config config = Config::load(experiment("toy_fabo"), {"policy.objective.delta_tt=3"});
    validate_experiment(config, registry);
    train_experiment(config, registry, dir.string());
    FAIL() << "expected a UserError";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("policy.objective.delta_tt"), std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(fs::exists(dir));
}

std::vector<nlohmann::json> metrics_lines(const fs::path& dir) {
  std::vector<nlohmann::json> lines;
  std::ifstream metrics(dir / "metrics.jsonl");
  for (std::string line; std::getline(metrics, line);) lines.push_back(nlohmann::json::parse(line));
  return lines;
}

// train.schedule_steps longer than the run: the run is the first part of the longer one, step
// for step (same losses, same learning rates), and ends with the learning rate above 0.
TEST(Train, ScheduleLongerThanTheRunIsTheStartOfTheLongerRun) {
  const Registry& registry = Registry::global();
  const std::vector<std::string> common = {"train.lr=1e-3", "train.warmup_steps=4",
                                           "train.log_every=10", "train.batch_size=32",
                                           "train.ema=false"};
  auto run = [&](const std::string& name, std::vector<std::string> overrides) {
    overrides.insert(overrides.end(), common.begin(), common.end());
    const Config config = Config::load(experiment("toy_cfm"), overrides);
    validate_experiment(config, registry);
    const fs::path dir = scratch(name);
    train_experiment(config, registry, dir.string());
    std::vector<nlohmann::json> lines = metrics_lines(dir);
    fs::remove_all(dir);
    return lines;
  };
  const auto short_run = run("schedule_short", {"train.steps=20", "train.schedule_steps=40"});
  const auto long_run = run("schedule_long", {"train.steps=40"});
  ASSERT_EQ(short_run.size(), 2u);
  ASSERT_EQ(long_run.size(), 4u);
  for (size_t i = 0; i < short_run.size(); ++i) {
    EXPECT_EQ(short_run[i]["step"], long_run[i]["step"]);
    EXPECT_EQ(short_run[i]["loss"].get<double>(), long_run[i]["loss"].get<double>());
    EXPECT_EQ(short_run[i]["lr"].get<double>(), long_run[i]["lr"].get<double>());
  }
  // Step 20 of a 40-step cosine (4 warm-up steps): 0.63 of the peak 1e-3.
  EXPECT_NEAR(short_run.back()["lr"].get<double>(), 0.63e-3, 0.01e-3);
}

TEST(Train, ScheduleShorterThanTheRunIsRefused) {
  const fs::path dir = scratch("schedule_bad");
  const Config config =
      Config::load(experiment("toy_cfm"), {"train.steps=20", "train.schedule_steps=10"});
  try {
    train_experiment(config, Registry::global(), dir.string());
    FAIL() << "expected a UserError";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("train.schedule_steps"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("at least train.steps (20)"), std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(fs::exists(dir));
}

TEST(Train, RefusesANonEmptyRunDirectory) {
  const fs::path dir = scratch("nonempty");
  fs::create_directories(dir);
  std::ofstream(dir / "keep.txt") << "x";
  const Config config = Config::load(experiment("toy_cfm"), {"train.steps=2"});
  EXPECT_THROW(train_experiment(config, Registry::global(), dir.string()), UserError);
  EXPECT_TRUE(fs::exists(dir / "keep.txt"));
  fs::remove_all(dir);
}

TEST(CandidateSelection, PicksTheCandidateThatContinuesThePrevious) {
  // previous [Tp=4, Da=1] = 0,1,2,3; overlap: previous steps [2, 4) vs candidates' [0, 2).
  const Tensor previous = Tensor::from_vector({4, 1}, {0, 1, 2, 3});
  const Tensor candidates = Tensor::from_vector({3, 4, 1}, {9, 9, 9, 9,  //
                                                            2, 3, 7, 7,  //
                                                            2, 4, 0, 0});
  EXPECT_EQ(select_by_overlap(previous, candidates, /*overlap_from=*/2, /*overlap=*/2), 1);
}

}  // namespace
}  // namespace efflow
