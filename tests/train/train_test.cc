// End to end on a toy task: train a few steps, find the run directory's files, evaluate, and
// reject bad input before anything is written. Plus the candidate-selection rule.
#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>

#include "../support/user_error.h"
#include "efflow/data/checkpoint_file.h"
#include "efflow/policy/candidate_selection.h"
#include "efflow/registry/schema.h"
#include "efflow/sim/toy_task.h"
#include "efflow/tensor/ops.h"
#include "efflow/tensor/threads.h"
#include "efflow/train/data_parallel.h"
#include "efflow/train/evaluate.h"
#include "efflow/train/experiment.h"
#include "efflow/train/progress.h"
#include "efflow/train/rollout.h"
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

// The config hash is stored in checkpoints, bundles and sweep manifests: its value for a given
// config must never change, or every earlier run is refused as "trained with another config".
// The literal is what efflow has always computed for this config.
TEST(Train, TheConfigHashOfAConfigNeverChanges) {
  const Config config = Config::parse("train:\n  steps: 5\n  lr: 0.001\n", "x.yaml");
  EXPECT_EQ(config.to_yaml(), "train:\n  steps: 5\n  lr: 0.001\n");
  EXPECT_EQ(config_hash(config), "7f90604a9c5b425e");
}

// config.yaml lists every default (here FABO's lambda_scale and delta_t, which toy_fabo leaves
// out), resolving is idempotent and survives the YAML round trip, and the config as given still
// hashes as it always did.
TEST(Train, RunConfigListsPluginDefaultsAndResolvesToItself) {
  const Registry& registry = Registry::global();
  const Config given = Config::load(experiment("toy_fabo"), {"train.steps=5"});
  ASSERT_EQ(given.find("policy.objective.lambda_scale"), nullptr) << given.to_yaml();
  validate_experiment(given, registry);
  const Config resolved = resolved_experiment_config(given, registry);
  for (const char* key : {"policy.objective.lambda_scale", "policy.objective.delta_t",
                          "train.grad_clip_norm", "eval.seed"}) {
    EXPECT_NE(resolved.find(key), nullptr) << key << " missing in\n" << resolved.to_yaml();
  }
  EXPECT_EQ(resolved.find("data"), nullptr) << "a toy experiment has no data section";
  EXPECT_EQ(resolved.find("policy.sampler"), nullptr) << "the objective's default stays implied";
  validate_experiment(resolved, registry);
  const std::string again = resolved_experiment_config(resolved, registry).to_yaml();
  EXPECT_EQ(again, resolved.to_yaml());
  const Config reread = Config::parse(resolved.to_yaml(), "config.yaml");
  EXPECT_EQ(config_hash(resolved_experiment_config(reread, registry)), config_hash(resolved));

  const fs::path dir = scratch("resolved");
  train_experiment(given, registry, dir.string());
  const Config saved = Config::load(run_config_path(dir.string()));
  EXPECT_EQ(saved.to_yaml(), resolved.to_yaml());
  const nn::Archive archive = nn::load_archive(run_checkpoint_path(dir.string(), "final"));
  EXPECT_EQ(archive.string_attribute("config_hash"), config_hash(given));
  EXPECT_EQ(archive.string_attribute("resolved_config_hash"), config_hash(resolved));
  fs::remove_all(dir);
}

// A run written before config.yaml listed the defaults (config.yaml as given, checkpoints with
// only the given config's hash) resumes, with the config given by a sweep or with its own
// config.yaml, exactly as an uninterrupted run, and its checkpoints evaluate, old and new.
TEST(Train, ARunWrittenWithoutItsDefaultsResumesAndEvaluates) {
  const Registry& registry = Registry::global();
  const Config given = Config::load(
      experiment("toy_fabo"), {"train.steps=30", "train.log_every=10", "train.batch_size=64"});
  validate_experiment(given, registry);
  const fs::path reference = scratch("old_reference");
  train_experiment(given, registry, reference.string());

  // Stopped before its first step: latest.h5 at step 0, then rewritten the old way.
  const fs::path old_run = scratch("old_run"), old_copy = scratch("old_run_copy");
  const std::atomic<bool> stop{true};
  TrainOptions stopped;
  stopped.stop = &stop;
  ASSERT_TRUE(train_experiment(given, registry, old_run.string(), stopped).interrupted);
  given.save(run_config_path(old_run.string()),
             {"resolved config of this run; `efflow train` this file to repeat it"});
  auto make_old = [](const std::string& checkpoint) {
    nn::Archive archive = nn::load_archive(checkpoint);
    ASSERT_TRUE(archive.has_attribute("resolved_config_hash"));
    archive.erase_attribute("resolved_config_hash");
    save_archive(archive, checkpoint);
  };
  make_old(run_checkpoint_path(old_run.string(), "latest"));
  fs::copy(old_run, old_copy, fs::copy_options::recursive);

  auto weights = [](const fs::path& run) {
    const nn::Archive archive = nn::load_archive(run_checkpoint_path(run.string(), "final"));
    std::vector<std::vector<double>> out;
    for (const char* group : {"model/params", "ema/params"}) {
      for (const std::string& name : archive.names_in(group)) {
        out.push_back(archive.get(std::string(group) + "/" + name).to_vector());
      }
    }
    return out;
  };
  TrainOptions resume;
  resume.resume = true;
  train_experiment(given, registry, old_run.string(), resume);  // a sweep's job config
  const Config own = Config::load(run_config_path(old_copy.string()));
  train_experiment(own, registry, old_copy.string(), resume);  // `efflow train --resume`
  const auto expected = weights(reference);
  ASSERT_FALSE(expected.empty());
  EXPECT_EQ(weights(old_run), expected);
  EXPECT_EQ(weights(old_copy), expected);
  // config.yaml stays as it was; the checkpoints keep the hash the run started with.
  EXPECT_EQ(Config::load(run_config_path(old_run.string())).to_yaml(), given.to_yaml());
  const std::string final_checkpoint = run_checkpoint_path(old_run.string(), "final");
  EXPECT_EQ(nn::load_archive(final_checkpoint).string_attribute("config_hash"), config_hash(given));

  ToyEvalOptions eval;
  eval.nfe = {1};
  eval.samples = 50;
  eval.projections = 4;
  const double new_checkpoint =
      evaluate_toy_run(old_run.string(), registry, eval).sliced_wasserstein[0];
  make_old(final_checkpoint);  // as the run would have finished before
  EXPECT_EQ(evaluate_toy_run(old_run.string(), registry, eval).sliced_wasserstein[0],
            new_checkpoint);
  // The old way still refuses an edited config.yaml.
  Config edited = given;
  edited.apply_override("train.lr=0.5");
  edited.save(run_config_path(old_run.string()));
  EXPECT_NE(test_support::user_error([&] {
              evaluate_toy_run(old_run.string(), registry, eval);
            }).find("trained with another config"),
            std::string::npos);
  for (const fs::path& dir : {reference, old_run, old_copy}) fs::remove_all(dir);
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

std::vector<std::vector<double>> parameter_grads(const Policy& policy) {
  std::vector<std::vector<double>> grads;
  for (const Tensor& p : policy.network().parameters()) {
    grads.push_back(p.grad().defined() ? p.grad().to_vector() : std::vector<double>());
  }
  return grads;
}

// Data-parallel shards: the summed gradients are those of the batch mean of the shards' losses
// (each shard's noise from its own fork of the step's generator, in shard order), the same on
// one thread and on two, bit for bit; one shard gives policy.loss() + backward() exactly; an
// error in a shard comes back as itself.
TEST(DataParallel, ShardGradientsAreTheBatchGradientsOnAnyNumberOfThreads) {
  const Registry& registry = Registry::global();
  const Config config = Config::load(experiment("toy_rotated_fabo_plain"));
  Experiment e = build_experiment(config, registry, 3);
  fit_normalizers(e);
  const Policy& policy = *e.policy;
  Rng draw(5);
  const std::vector<int64_t> index = {0, 7, 3, 12, 9, 4, 21, 2, 15, 11};
  const TrainingRows rows = e.data->training_rows(index, draw);
  const int64_t batch = static_cast<int64_t>(index.size()), shards = 3;  // 3 + 3 + 4 rows

  // By hand: the shards' losses weighted by their share, one backward pass.
  Rng reference_rng(7);
  std::vector<Rng> forks;
  for (int64_t k = 0; k < shards; ++k) forks.push_back(reference_rng.fork());
  Tensor weighted;
  double expected_total = 0;
  for (int64_t k = 0; k < shards; ++k) {
    const int64_t begin = batch * k / shards, end = batch * (k + 1) / shards;
    TensorDict part;
    for (const auto& [key, x] : rows.observations) part[key] = slice(x, 0, begin, end);
    const LossTerms loss = policy.loss(part, slice(rows.actions, 0, begin, end), forks[k]);
    const double share = static_cast<double>(end - begin) / static_cast<double>(batch);
    expected_total += share * loss.total.item();
    const Tensor term = mul_scalar(loss.total, share);
    weighted = weighted.defined() ? add(weighted, term) : term;
  }
  weighted.backward();
  const auto expected = parameter_grads(policy);
  policy.network().zero_grad();

  const int threads_before = num_threads();
  std::vector<std::vector<std::vector<double>>> by_threads;
  for (int threads : {1, 2}) {
    set_num_threads(threads);
    Rng rng(7);
    const LossTerms loss = loss_and_gradients(policy, rows.observations, rows.actions, shards, rng);
    EXPECT_NEAR(loss.total.item(), expected_total, 1e-6 * std::abs(expected_total));
    EXPECT_EQ(rng.state(), reference_rng.state());  // the step's generator moved by the forks
    EXPECT_FALSE(loss.terms.empty());
    by_threads.push_back(parameter_grads(policy));
    policy.network().zero_grad();
  }
  set_num_threads(threads_before);
  EXPECT_EQ(by_threads[0], by_threads[1]);
  ASSERT_EQ(by_threads[0].size(), expected.size());
  for (size_t i = 0; i < expected.size(); ++i) {
    ASSERT_EQ(by_threads[0][i].size(), expected[i].size()) << i;
    for (size_t j = 0; j < expected[i].size(); ++j) {
      EXPECT_NEAR(by_threads[0][i][j], expected[i][j], 1e-5 * (1 + std::abs(expected[i][j])))
          << "parameter " << i << " element " << j;
    }
  }

  // One shard: the plain step.
  Rng plain_rng(9), shard_rng(9);
  policy.loss(rows.observations, rows.actions, plain_rng).total.backward();
  const auto plain = parameter_grads(policy);
  policy.network().zero_grad();
  loss_and_gradients(policy, rows.observations, rows.actions, 1, shard_rng);
  EXPECT_EQ(parameter_grads(policy), plain);
  policy.network().zero_grad();

  // A shard's UserError reaches the caller with its message.
  TensorDict missing = rows.observations;
  missing.erase("angle");
  Rng error_rng(1);
  const std::string message = test_support::user_error(
      [&] { loss_and_gradients(policy, missing, rows.actions, 2, error_rng); });
  EXPECT_NE(message.find("'angle' is missing"), std::string::npos) << message;
}

TEST(Train, MoreDataParallelShardsThanTheBatchAreRefused) {
  const fs::path dir = scratch("data_parallel_bad");
  const Config config = Config::load(
      experiment("toy_cfm"), {"train.steps=2", "train.batch_size=4", "train.data_parallel=5"});
  const std::string message =
      test_support::user_error([&] { train_experiment(config, Registry::global(), dir.string()); });
  EXPECT_NE(message.find("train.data_parallel"), std::string::npos) << message;
  EXPECT_FALSE(fs::exists(dir));
}

// A run gives the same weights, bit for bit, on 1, 2 and 3 threads, with and without
// data-parallel shards: the GEMMs split by fixed row blocks and the reductions (GroupNorm's
// weight gradients) by blocks of their sizes alone. A UNet field, so that GroupNorm is in it.
TEST(Train, WeightsDoNotDependOnTheThreadCount) {
  const int threads_before = num_threads();
  auto final_weights = [&](int threads, int shards) {
    const Config config =
        Config::load(experiment("toy_rotated_fabo_plain"),
                     {"train.steps=6", "train.log_every=3", "train.batch_size=256",
                      "train.data_parallel=" + std::to_string(shards),
                      "train.threads=" + std::to_string(threads)});
    const fs::path dir =
        scratch("threads_" + std::to_string(threads) + "_" + std::to_string(shards));
    train_experiment(config, Registry::global(), dir.string());
    const nn::Archive archive = nn::load_archive((dir / "checkpoints/final.h5").string());
    std::vector<std::vector<double>> weights;
    for (const char* group : {"model/params", "ema/params"}) {
      for (const std::string& name : archive.names_in(group)) {
        weights.push_back(archive.get(std::string(group) + "/" + name).to_vector());
      }
    }
    fs::remove_all(dir);
    return weights;
  };
  for (int shards : {1, 2}) {
    const auto one = final_weights(1, shards);
    ASSERT_FALSE(one.empty());
    for (int threads : {2, 3}) {
      EXPECT_EQ(one, final_weights(threads, shards))
          << threads << " threads, " << shards << " shards";
    }
  }
  set_num_threads(threads_before);
}

// Losses of any scale stay readable: FABO's total is of order 1e-5 to 1e-4.
TEST(Progress, LossesAreShownWithSignificantDigits) {
  EXPECT_EQ(significant_digits(3.21e-5), "3.21e-05");
  EXPECT_EQ(significant_digits(0.000123456), "0.0001235");
  EXPECT_EQ(significant_digits(0.123456), "0.1235");
  EXPECT_EQ(significant_digits(1234.5678), "1235");
  EXPECT_EQ(significant_digits(0.5, 2), "0.5");
  std::vector<RolloutResult> results(3);
  results[0].nfe = 1;
  results[0].success_rate = 0.4;
  results[1].nfe = 3;
  results[1].success_rate = 0.55;
  results[2].nfe = 10;
  results[2].sampler = "ddim";
  results[2].success_rate = 1;
  EXPECT_EQ(rollout_success_summary(results), "success nfe1 0.40, nfe3 0.55, ddim_nfe10 1.00");
  EXPECT_EQ(rollout_success_summary({}), "");
}

TEST(Eval, EachEvaluationHasAFileNamedByCheckpointNfesAndSize) {
  EXPECT_EQ(evaluation_file_name("final", {"nfe1", "nfe3"}, "ep50"), "final_nfe1-3_ep50.json");
  EXPECT_EQ(evaluation_file_name("best", {"nfe1", "ddim_nfe10", "ddim_nfe20"}, "ep100", 7),
            "best_nfe1_ddim_nfe10-20_ep100_seed7.json");
  EXPECT_EQ(evaluation_file_name("latest", {"ddim_nfe5"}, "ep2"), "latest_ddim_nfe5_ep2.json");
}

// Two evaluations of one toy run keep a file each under evals/; eval.json is the latest.
TEST(Eval, ToyEvaluationsKeepTheirOwnFilesAndEvalJsonIsTheLatest) {
  const Registry& registry = Registry::global();
  const Config config = Config::load(experiment("toy_fabo"),
                                     {"train.steps=5", "train.log_every=5", "train.batch_size=32"});
  validate_experiment(config, registry);
  const fs::path dir = scratch("evals");
  train_experiment(config, registry, dir.string());
  ToyEvalOptions options = toy_eval_options(dir.string());  // the run's seed: no _seed in names
  options.samples = 40;
  options.projections = 4;
  options.nfe = {1, 2};
  evaluate_toy_run(dir.string(), registry, options);
  options.nfe = {5};
  options.use_ema = false;
  evaluate_toy_run(dir.string(), registry, options);
  auto slurp = [](const fs::path& file) {
    std::ifstream in(file);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  const fs::path first = dir / "evals/final_nfe1-2_samples40.json";
  const fs::path second = dir / "evals/final-raw_nfe5_samples40.json";
  ASSERT_TRUE(fs::exists(first));
  ASSERT_TRUE(fs::exists(second));
  EXPECT_EQ(nlohmann::json::parse(slurp(first))["nfe"], nlohmann::json({1, 2}));
  EXPECT_EQ(slurp(dir / "eval.json"), slurp(second));
  EXPECT_EQ(nlohmann::json::parse(slurp(second))["file"], "evals/final-raw_nfe5_samples40.json");
  int files = 0;
  for (const auto& entry : fs::directory_iterator(dir / "evals")) {
    EXPECT_EQ(entry.path().extension(), ".json") << entry.path();  // no temporary left
    ++files;
  }
  EXPECT_EQ(files, 2);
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
