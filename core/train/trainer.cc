#include "efflow/train/trainer.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>

#include "efflow/base/atomic_file.h"
#include "efflow/base/checksum.h"
#include "efflow/base/version.h"
#include "efflow/data/checkpoint_file.h"
#include "efflow/nn/adamw.h"
#include "efflow/nn/ema.h"
#include "efflow/nn/grad_clip.h"
#include "efflow/nn/schedule.h"
#include "efflow/registry/schema.h"
#include "efflow/tensor/ops.h"
#include "efflow/tensor/threads.h"
#include "efflow/train/data_parallel.h"
#include "efflow/train/diagnostics.h"
#include "efflow/train/evaluate.h"
#include "efflow/train/experiment.h"
#include "efflow/train/progress.h"
#include "efflow/train/symmetry_check.h"

namespace efflow {
namespace {

namespace fs = std::filesystem;

// Upper bounds of counts (steps and the like): far beyond any run, small enough that the
// arithmetic on them cannot overflow.
constexpr double kMaxCount = 1e9;

ConfigSchema train_schema() {
  ConfigSchema s("training loop");
  s.field({"steps", ParamType::kInt, int64_t{2000}, "optimiser steps",
           ParamDomain::between(1, kMaxCount)});
  s.field({"batch_size", ParamType::kInt, int64_t{80}, "samples per step",
           ParamDomain::between(1, 65536)});
  s.field(
      {"lr", ParamType::kDouble, 1e-4, "peak learning rate (AdamW)", ParamDomain::at_least(0.0)});
  s.field({"beta1", ParamType::kDouble, 0.95, "AdamW beta1"});
  s.field({"beta2", ParamType::kDouble, 0.999, "AdamW beta2"});
  s.field({"weight_decay", ParamType::kDouble, 1e-6, "AdamW decoupled weight decay"});
  s.field({"warmup_steps", ParamType::kInt, int64_t{500}, "linear warm-up before the cosine",
           ParamDomain::between(0, kMaxCount)});
  s.field({"schedule_steps", ParamType::kInt, int64_t{0},
           "steps the cosine spans (0: train.steps); more than train.steps ends the run with the "
           "learning rate still above 0, as if stopped early in a longer run",
           ParamDomain::between(0, kMaxCount)});
  s.field({"ema", ParamType::kBool, true, "keep an EMA of the weights (evaluation uses it)"});
  // Out of range is refused, never wrapped or read as "off": a non-positive ema_max or a
  // negative ema_power would make the EMA a copy, a negative clip norm would turn clipping off.
  s.field({"ema_power", ParamType::kDouble, 0.75, "EMA decay 1 - (1 + step)^-power",
           ParamDomain::above(0.0).and_at_most(100)});
  s.field({"ema_max", ParamType::kDouble, 0.9999, "EMA decay cap",
           ParamDomain::above(0.0).and_at_most(1.0)});
  s.field({"grad_clip_norm", ParamType::kDouble, 0.0, "global-norm clipping; 0 = off (reference)",
           ParamDomain::at_least(0)});
  s.field({"seed", ParamType::kInt, int64_t{0}, "seed of the run (weights, data, noise)",
           ParamDomain::between(0, 4294967295.0)});
  s.field({"log_every", ParamType::kInt, int64_t{100}, "steps between metrics.jsonl lines",
           ParamDomain::between(1, kMaxCount)});
  s.field({"checkpoint_every", ParamType::kInt, int64_t{0}, "steps between checkpoints; 0 = end",
           ParamDomain::between(0, kMaxCount)});
  s.field({"threads", ParamType::kInt, int64_t{0}, "threads (0: --threads / all cores)",
           ParamDomain::between(0, 1024)});
  s.field({"data_parallel", ParamType::kInt, int64_t{1},
           "shards of each batch whose forward and backward passes run at once, one thread "
           "each (at most the thread count); each shard draws its own noise, so the weights "
           "depend on this number and not on the thread count",
           ParamDomain::between(1, 1024)});
  s.field({"diagnose_every", ParamType::kInt, int64_t{0},
           "steps between the one-step diagnostics on held-out windows (mask/valid) of the EMA "
           "policy, logged as 'diagnostics' in metrics.jsonl (train/diagnostics.h); also at "
           "the end. 0 = off",
           ParamDomain::between(0, kMaxCount)});
  return s;
}
EFFLOW_CONFIG_SECTION("train", train_schema);

std::string timestamp() {
  const std::time_t now = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y%m%d-%H%M%S", std::localtime(&now));
  return buf;
}

// A fresh run's directory, taken for this run and given up again if the run fails before
// it wrote a checkpoint: a run stopped by bad input (a throwing plugin, a NaN loss at step 2)
// leaves nothing behind to be mistaken for a result. What it created is removed (the
// directory itself when this run made it, else only the files in it); once a checkpoint
// exists, the directory holds work and stays.
class RunDirectoryClaim {
 public:
  // `run_dir` empty: a new runs/<name>/<timestamp> directory.
  RunDirectoryClaim(const Config& config, const std::string& run_dir) {
    std::error_code ec;
    if (run_dir.empty()) {
      dir_ = default_run_dir(config);
      made_dir_ = true;
    } else {
      dir_ = run_dir;
      if (fs::exists(dir_) && !fs::is_empty(dir_)) {
        throw UserError(dir_ + ": run directory exists and is not empty (choose another --out)");
      }
      made_dir_ = !fs::exists(dir_);
    }
    fs::create_directories(fs::path(dir_) / "checkpoints", ec);
    if (ec) {
      release();
      throw UserError(dir_ + ": cannot create the run directory: " + ec.message());
    }
    uncaught_at_start_ = std::uncaught_exceptions();
  }
  ~RunDirectoryClaim() {
    if (std::uncaught_exceptions() > uncaught_at_start_ && !has_checkpoint(dir_)) release();
  }
  RunDirectoryClaim(const RunDirectoryClaim&) = delete;
  RunDirectoryClaim& operator=(const RunDirectoryClaim&) = delete;

  const std::string& dir() const { return dir_; }
  static bool has_checkpoint(const std::string& dir) {
    std::error_code ec;
    return fs::exists(run_checkpoint_path(dir, "latest"), ec) ||
           fs::exists(run_checkpoint_path(dir, "best"), ec);
  }

 private:
  void release() noexcept {
    std::error_code ec;
    if (made_dir_) {
      fs::remove_all(dir_, ec);
      return;
    }
    for (const char* created : {"config.yaml", "metrics.jsonl", "run.json", "checkpoints"})
      fs::remove_all(fs::path(dir_) / created, ec);
  }

  std::string dir_;
  bool made_dir_ = false;
  int uncaught_at_start_ = 0;
};

// Everything the loop's future depends on, so that a run resumed from it continues exactly as
// the uninterrupted run would have: weights, EMA with its update count, optimiser moments,
// the random stream (data order and noise), the loss window and the best success so far.
struct LoopState {
  int64_t step = 0;
  double window_loss = 0;
  int64_t window = 0;
  double best_score = -1;
};

// What a checkpoint says of the config it was trained with: `given` is the hash of the config
// as given (what checkpoints have always carried, so sweeps and older readers keep matching),
// `resolved` that of its resolved form (what a run directory's config.yaml holds since it
// lists the defaults), by which checkpoints are matched when they carry it.
struct CheckpointHashes {
  std::string given, resolved;
};

void save_checkpoint(const std::string& path, const CheckpointHashes& hash,
                     const PolicyNetwork& model, const nn::EmaModel* ema,
                     const nn::AdamW& optimizer, const Rng& rng, const LoopState& state) {
  nn::Archive archive;
  archive.set_attribute("config_hash", hash.given);
  archive.set_attribute("resolved_config_hash", hash.resolved);
  nn::write_module(archive, "model", model);
  if (ema) nn::write_ema(archive, "ema", *ema);
  nn::write_optimizer(archive, "optimizer", optimizer);
  archive.set_attribute("step", state.step);
  archive.set_attribute("rng", rng.state());
  archive.set_attribute("window_loss", state.window_loss);
  archive.set_attribute("window", state.window);
  archive.set_attribute("best_score", state.best_score);
  save_archive(archive, path);
}

LoopState load_checkpoint(const nn::Archive& archive, PolicyNetwork& model, nn::EmaModel* ema,
                          nn::AdamW& optimizer, Rng& rng) {
  nn::read_module(archive, "model", model);
  if (ema) nn::read_ema(archive, "ema", *ema);
  nn::read_optimizer(archive, "optimizer", optimizer);
  rng.set_state(archive.string_attribute("rng"));
  LoopState state;
  state.step = archive.int_attribute("step");
  state.window_loss = archive.double_attribute("window_loss");
  state.window = archive.int_attribute("window");
  state.best_score = archive.double_attribute("best_score");
  return state;
}

// Whether a checkpoint was trained with `run_config` (a run directory's config.yaml, resolved or,
// in a run written before config.yaml listed the defaults, as given). One that carries its
// resolved hash matches every form of its config; an older one only the text it was hashed from.
bool trained_with(const nn::Archive& archive, const Config& run_config, const Registry& registry) {
  if (archive.has_attribute("resolved_config_hash")) {
    return archive.string_attribute("resolved_config_hash") ==
           config_hash(resolved_experiment_config(run_config, registry));
  }
  // Checkpoints written before the hash was stored have none; they are checked by shape only.
  return !archive.has_attribute("config_hash") ||
         archive.string_attribute("config_hash") == config_hash(run_config);
}

// The first key whose value differs between two configs ("" when they are the same).
std::string first_difference(const ConfigNode& a, const ConfigNode& b, const std::string& path) {
  if (a.same_value(b)) return "";
  if (a.is_map() && b.is_map()) {
    std::vector<std::string> keys = a.keys();
    for (const std::string& k : b.keys()) {
      if (!a.has(k)) keys.push_back(k);
    }
    for (const std::string& k : keys) {
      const std::string sub = path.empty() ? k : path + "." + k;
      if (!a.has(k) || !b.has(k)) return sub;
      const std::string d = first_difference(a.at(k), b.at(k), sub);
      if (!d.empty()) return d;
    }
  }
  return path.empty() ? "(root)" : path;
}

// metrics.jsonl keeps the lines up to `step` (a killed run may have logged past its last
// checkpoint), and the trainer appends from there. Only the last line may be cut (by the
// kill); a damaged line before it is refused by its number, not silently dropped with all
// that follows it.
void truncate_metrics(const fs::path& file, int64_t step) {
  std::vector<std::string> lines;
  {
    std::ifstream in(file);
    for (std::string line; std::getline(in, line);) lines.push_back(line);
  }
  size_t last = lines.size();
  while (last > 0 && lines[last - 1].empty()) --last;
  std::string kept;
  for (size_t i = 0; i < last; ++i) {
    if (lines[i].empty()) continue;
    int64_t line_step = 0;
    try {
      line_step = nlohmann::json::parse(lines[i]).at("step").get<int64_t>();
    } catch (const nlohmann::json::exception&) {
      if (i + 1 == last) break;  // the line the kill cut
      throw UserError(file.string() + ":" + std::to_string(i + 1) +
                      ": not a metrics line (a JSON object with a step); the file was edited or "
                      "damaged, so the run cannot resume from it");
    }
    if (line_step <= step) kept += lines[i] + "\n";
  }
  write_file_atomically(file.string(), kept);
}

// run.json: who made the run, beside config.yaml (what it trained): efflow's version and
// commit, the host, the thread and shard counts, the files and overrides the config came from,
// and the library, version and path of every plugin the config names. A resume appends the
// same facts under "resumes", so a run trained over several sessions says so.
void write_run_record(const std::string& run_dir, const Config& config, const Registry& registry,
                      int64_t data_parallel, bool resumed, int64_t from_step,
                      const std::vector<std::string>& warnings) {
  char host[256] = "unknown";
  ::gethostname(host, sizeof host - 1);
  const std::time_t now = std::time(nullptr);
  char when[32];
  std::strftime(when, sizeof when, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  nlohmann::json session = {{"efflow_version", efflow_version()},
                            {"git_commit", efflow_git_commit()},
                            {"host", host},
                            {"started", when},
                            {"threads", num_threads()},
                            {"data_parallel", data_parallel}};
  if (!warnings.empty()) session["warnings"] = warnings;
  const fs::path path = fs::path(run_dir) / "run.json";
  nlohmann::json record;
  if (resumed) {
    try {
      std::ifstream in(path);
      if (in) record = nlohmann::json::parse(in);
    } catch (const nlohmann::json::exception&) {
      record = nlohmann::json::object();  // an unreadable record is replaced, not trusted
    }
    session["from_step"] = from_step;
    record["resumes"].push_back(session);
  } else {
    record = session;
    record["config_sources"] = config.sources();
    nlohmann::json plugins = nlohmann::json::array();
    auto add = [&](const char* kind, const ConfigNode* block) {
      if (!block || !block->is_map() || !block->has("type")) return;
      const std::string name = block->at("type").as_string();
      if (!registry.has(kind, name)) return;
      const PluginComponent& c = registry.find(kind, name, "");
      plugins.push_back({{"kind", kind},
                         {"name", name},
                         {"library", c.library_name},
                         {"version", c.library_version},
                         {"path", c.library_path}});
    };
    add(Encoder::kKind, config.find("policy.encoder"));
    add(VelocityField::kKind, config.find("policy.velocity_field"));
    add(Objective::kKind, config.find("policy.objective"));
    add(Sampler::kKind, config.find("policy.sampler"));
    add(Task::kKind, config.find("task"));
    add(ToyTask::kKind, config.find("task"));
    add(Sampler::kKind, config.find("eval.extra_sampler"));
    record["plugins"] = plugins;
  }
  write_file_atomically(path.string(), record.dump(2) + "\n");
}

}  // namespace

std::string default_run_dir(const Config& config) {
  const ConfigNode* name = config.find("name");
  const fs::path base = fs::path("runs") / (name ? name->as_string() : "run") / timestamp();
  std::error_code ec;
  fs::create_directories(base.parent_path(), ec);
  // Runs started in the same second (a sweep) get -2, -3, ...: creating the directory is the
  // atomic claim, so two processes never share one.
  for (int n = 1;; ++n) {
    const fs::path dir = n == 1 ? base : fs::path(base.string() + "-" + std::to_string(n));
    if (fs::create_directory(dir, ec)) return dir.string();
    if (ec) throw UserError(dir.string() + ": cannot create the run directory: " + ec.message());
  }
}

std::string config_hash(const Config& config) {
  // FNV-1a from 1469598103934665603, a digit short of FNV's offset basis: the basis this hash
  // has always had. Checkpoints, bundles and sweep manifests store these hashes, so it stays.
  constexpr uint64_t kConfigHashBasis = 1469598103934665603ull;
  const std::string text = config.to_yaml();
  const uint64_t h = fnv1a64(text.data(), text.size(), kConfigHashBasis);
  char out[17];
  std::snprintf(out, sizeof out, "%016llx", static_cast<unsigned long long>(h));
  return out;
}

void load_policy_weights(const std::string& checkpoint, const Config& config,
                         const Registry& registry, PolicyNetwork& network, bool use_ema) {
  const nn::Archive archive = nn::load_archive(checkpoint);
  if (!trained_with(archive, config, registry)) {
    throw UserError(checkpoint +
                    ": trained with another config than the run's config.yaml (was it edited "
                    "after training?); evaluate with the config the run was trained with");
  }
  // A run trained with train.ema=false has no "ema" group.
  const bool ema = use_ema && archive.contains("ema/buffers/normalizers.action.scale");
  const std::string group = ema ? "ema" : "model";
  nn::read_module(archive, group, network);
  for (const auto& [name, p] : network.named_parameters()) {
    for (double v : p.to_vector()) {
      if (!std::isfinite(v)) {
        throw UserError(checkpoint + ": " + group + "/params/" + name +
                        " holds a non-finite value (the run diverged?)");
      }
    }
  }
  network.eval();
}

std::string run_config_path(const std::string& run_dir) {
  return (fs::path(run_dir) / "config.yaml").string();
}

std::string run_checkpoint_path(const std::string& run_dir, const std::string& tag) {
  return (fs::path(run_dir) / "checkpoints" / (tag + ".h5")).string();
}

void check_train_options(const Config& config) {
  const Params train = experiment_schema().sections().at("train").params(
      config.find("train") ? *config.find("train") : ConfigNode());
  const int64_t steps = train.get_int("steps"), batch = train.get_int("batch_size");
  if (steps < 1) config.at("train.steps").fail("expected >= 1");
  if (batch < 1) config.at("train.batch_size").fail("expected >= 1");
  if (train.get_int("data_parallel") > batch) {
    config.at("train.data_parallel")
        .fail("expected at most train.batch_size (" + std::to_string(batch) + ") shards");
  }
  const int64_t schedule_steps = train.get_int("schedule_steps");
  if (schedule_steps != 0 && schedule_steps < steps) {
    // Past its end the cosine would rise again.
    config.at("train.schedule_steps")
        .fail("expected 0 (the run's train.steps) or at least train.steps (" +
              std::to_string(steps) + ")");
  }
}

TrainOutcome train_experiment(const Config& config, const Registry& registry,
                              const std::string& run_dir_given, const TrainOptions& options) {
  const Params train = experiment_schema().sections().at("train").params(
      config.find("train") ? *config.find("train") : ConfigNode());
  const int64_t steps = train.get_int("steps"), batch = train.get_int("batch_size");
  const int64_t log_every = std::max<int64_t>(1, train.get_int("log_every"));
  const int64_t checkpoint_every = train.get_int("checkpoint_every");
  const uint64_t seed = static_cast<uint64_t>(train.get_int("seed"));
  check_train_options(config);
  const int64_t data_parallel = train.get_int("data_parallel");
  const int64_t schedule_steps = train.get_int("schedule_steps");
  if (train.get_int("threads") > 0) set_num_threads(static_cast<int>(train.get_int("threads")));
  (void)num_threads();  // a bad EFFLOW_NUM_THREADS fails here, before a run directory exists

  // Everything that can fail on bad input happens before the run directory exists.
  Experiment experiment = build_experiment(config, registry, seed);
  Policy& policy = *experiment.policy;
  const DataSource& data = *experiment.data;
  Rng rng(seed + 1);
  rng.fork();  // the toy data source drew its training set from this fork
  std::vector<std::string> warnings;
  {  // every training row, unturned: read once, released before training
    const TrainingRows demonstrated = data.normalizer_rows();
    fit_normalizers(experiment, demonstrated);
    warnings = symmetry_warnings(experiment, demonstrated);
  }
  for (const std::string& w : warnings) std::cerr << "efflow train: warning: " << w << "\n";

  std::unique_ptr<Policy> ema_policy;
  std::unique_ptr<nn::EmaModel> ema;
  if (train.get_bool("ema")) {
    ema_policy = build_policy(config, registry, data.shapes(), seed);
    nn::EmaOptions ema_options;
    ema_options.power = train.get_double("ema_power");
    ema_options.max_value = train.get_double("ema_max");
    // The EMA network shares nothing with the trained one; it starts as a copy of it.
    std::shared_ptr<nn::Module> averaged(&ema_policy->network(), [](nn::Module*) {});
    ema = std::make_unique<nn::EmaModel>(averaged, policy.network(), ema_options);
  }
  const Policy& evaluated = ema_policy ? *ema_policy : policy;
  std::optional<SimEvaluation> evaluation;
  if (!experiment.is_toy()) evaluation = sim_evaluation(config, experiment);
  // Rollouts in the task's simulator; a data-only experiment has none (its evaluation is the
  // validation loss and the diagnostics on mask/valid).
  const bool rollouts = evaluation && evaluation->make_task;
  const int64_t diagnose_every = train.get_int("diagnose_every");
  // The held-out windows serve the validation loss at every evaluation (when the file has
  // them) and the one-step diagnostics (which require them).
  const bool validate = !experiment.is_toy() && data.has_held_out_demos();
  std::optional<OneStepProbe> probe;
  if (diagnose_every > 0 || validate) {
    const std::unique_ptr<DataSource> held_out = build_held_out_data(config, registry);
    OneStepProbeOptions probe_options;
    probe_options.nfe = evaluation->options.nfe;
    probe_options.seed = evaluation->options.seed;
    probe.emplace(*held_out, probe_options);
  }
  nn::AdamWOptions adam;
  adam.lr = train.get_double("lr");
  adam.beta1 = train.get_double("beta1");
  adam.beta2 = train.get_double("beta2");
  adam.weight_decay = train.get_double("weight_decay");
  nn::AdamW optimizer(policy.network().named_parameters(), adam);
  nn::CosineWarmupSchedule schedule;
  schedule.warmup_steps = train.get_int("warmup_steps");
  schedule.total_steps = schedule_steps != 0 ? schedule_steps : steps;
  const double clip = train.get_double("grad_clip_norm");
  const std::vector<Tensor> parameters = policy.network().parameters();

  const Config resolved = resolved_experiment_config(config, registry);
  CheckpointHashes hash{config_hash(config), config_hash(resolved)};
  LoopState state;
  std::optional<RunDirectoryClaim> claim;
  if (!options.resume) claim.emplace(config, run_dir_given);
  const std::string run_dir = claim ? claim->dir() : run_dir_given;
  const fs::path metrics_path = fs::path(run_dir) / "metrics.jsonl";
  if (options.resume) {
    const std::string saved_path = run_config_path(run_dir);
    if (!fs::exists(saved_path)) {
      throw UserError(run_dir + ": not a run directory to resume (no config.yaml)");
    }
    const Config saved = Config::load(saved_path);
    // Compared resolved: config.yaml lists the defaults that the config given (a sweep's job
    // config) leaves out, and one written before it did lists none.
    const std::string changed =
        first_difference(resolved_experiment_config(saved, registry).root(), resolved.root(), "");
    if (!changed.empty()) {
      throw UserError(saved_path + ": " + changed +
                      ": differs from the config given; a run resumes only with the config it "
                      "started with");
    }
    // The checkpoints carry the hash of the config they were trained with: a config.yaml
    // edited after them (the config given equals it, so the check above passes) is refused
    // rather than resumed under the old weights or restarted over them.
    // Each checkpoint is read once (a read runs the file in a child process first).
    std::optional<nn::Archive> latest;
    for (const char* tag : {"latest", "final"}) {
      const std::string checkpoint = run_checkpoint_path(run_dir, tag);
      if (!fs::exists(checkpoint)) continue;
      nn::Archive archive = nn::load_archive(checkpoint);
      if (!trained_with(archive, saved, registry)) {
        throw UserError(checkpoint + ": trained with another config than " + saved_path +
                        " (was it edited after training?); a run resumes only with the config "
                        "it started with");
      }
      if (std::string(tag) == "latest") latest = std::move(archive);
    }
    if (latest) {
      state = load_checkpoint(*latest, policy.network(), ema.get(), optimizer, rng);
      // The run goes on under the hash it started with: the config given on resume may be
      // config.yaml itself (`train --resume RUN_DIR`), whose text is the resolved one.
      if (latest->has_attribute("config_hash")) {
        hash.given = latest->string_attribute("config_hash");
      }
    } else {
      hash.given = config_hash(saved);
    }
    // Without a checkpoint the run starts over: same seed, same result.
    truncate_metrics(metrics_path, state.step);
  } else {
    resolved.save(run_config_path(run_dir), {"resolved config of this run, defaults included; "
                                             "`efflow train` this file to repeat it"});
  }
  if (!options.resume) write_file_atomically(metrics_path.string(), "");
  write_run_record(run_dir, config, registry, data_parallel, options.resume, state.step, warnings);
  CheckedAppendFile metrics(metrics_path.string());

  const int64_t rows = data.size();
  // Passes over the training rows (windows): reports count learning speed in epochs.
  auto epoch_of = [&](int64_t step) {
    return static_cast<double>(step) * static_cast<double>(batch) / static_cast<double>(rows);
  };
  ProgressBar progress("train " + experiment.objective_name, steps, log_every, stderr, state.step);
  double& window_loss = state.window_loss;
  int64_t& window = state.window;
  double& best_score = state.best_score;
  std::string last_success;
  TrainOutcome outcome;
  outcome.run_dir = run_dir;
  // Rollouts of the evaluated (EMA) policy: a metrics line, and checkpoints/best.h5 when the
  // success rate at the first NFE improves (at the evaluations that run it: eval.slow_nfe).
  auto evaluate_now = [&](int64_t step) {
    const auto start = std::chrono::steady_clock::now();
    const std::optional<int64_t> during =
        step == steps ? std::nullopt : std::optional<int64_t>(step);
    const std::vector<RolloutResult> results = evaluation->run(evaluated, during);
    const double velocity_change = evaluation->velocity_change(evaluated);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    // eval_s lets tables separate training time from evaluation time (elapsed_s has both).
    nlohmann::json line = {{"step", step},
                           {"epoch", epoch_of(step)},
                           {"eval", nlohmann::json::parse(rollout_summary_text(results))},
                           {"eval_s", seconds}};
    if (std::isfinite(velocity_change)) line["velocity_change"] = velocity_change;
    metrics.append(line.dump() + "\n");
    const std::vector<int>& first = evaluation->options.nfe;
    if (results.empty() || (!first.empty() && !evaluation->runs_nfe(first.front(), during))) {
      return;
    }
    const double score = results.front().success_rate;
    last_success = " | " + rollout_success_summary(results);
    if (score > best_score) {
      best_score = score;
      state.step = step;
      save_checkpoint(run_checkpoint_path(run_dir, "best"), hash, policy.network(), ema.get(),
                      optimizer, rng, state);
    }
    outcome.last_success_rate = score;
    outcome.best_success_rate = best_score;
  };
  // The one-step diagnostics of the evaluated (EMA) policy: a metrics line and the progress line.
  std::string last_diagnostics;
  auto diagnose_now = [&](int64_t step) {
    const OneStepDiagnostics d = probe->measure(evaluated);
    nlohmann::json line = {{"step", step},
                           {"epoch", epoch_of(step)},
                           {"diagnostics", nlohmann::json::parse(one_step_diagnostics_json(d))}};
    metrics.append(line.dump() + "\n");
    last_diagnostics = " | " + one_step_diagnostics_summary(d);
  };
  // The validation loss of the evaluated (EMA) policy on the held-out windows: a metrics line
  // and the progress line. The probe draws its noise from a generator of its own.
  std::string last_validation;
  auto validate_now = [&](int64_t step) {
    const ValidationLoss v =
        probe->validation_loss(evaluated, TrainingProgress{.step = step, .total_steps = steps});
    nlohmann::json line = {{"step", step},
                           {"epoch", epoch_of(step)},
                           {"validation", nlohmann::json::parse(validation_loss_json(v))}};
    metrics.append(line.dump() + "\n");
    last_validation = " | val " + significant_digits(v.total);
  };
  auto stop_requested = [&] { return options.stop && options.stop->load(); };
  for (int64_t step = state.step + 1; step <= steps; ++step) {
    if (stop_requested()) {
      state.step = step - 1;
      save_checkpoint(run_checkpoint_path(run_dir, "latest"), hash, policy.network(), ema.get(),
                      optimizer, rng, state);
      outcome.steps = state.step;
      outcome.seconds = progress.elapsed_s();
      outcome.interrupted = true;
      progress.finish("stopped at step " + std::to_string(state.step) + " (latest.h5; --resume)");
      return outcome;
    }
    std::vector<int64_t> index(batch);
    for (int64_t& i : index) i = rng.uniform_int(0, rows);
    const TrainingRows batch_rows = data.training_rows(index, rng);
    const TensorDict& obs = batch_rows.observations;
    const Tensor& actions = batch_rows.actions;
    optimizer.set_lr(adam.lr * schedule.multiplier(step - 1));
    optimizer.zero_grad();
    // The steps taken before this one: restored exactly by a resume, the same for every shard.
    const TrainingProgress at{.step = step - 1, .total_steps = steps};
    LossTerms loss = loss_and_gradients(policy, obs, actions, data_parallel, rng, at);
    if (clip > 0) nn::clip_grad_norm(parameters, clip);
    optimizer.step();
    if (ema) ema->update(policy.network());

    const double value = loss.total.item();
    if (!std::isfinite(value)) {
      const std::string latest = run_checkpoint_path(run_dir, "latest");
      const std::string kept =
          RunDirectoryClaim::has_checkpoint(run_dir)
              ? "the last checkpoint before it is " +
                    (fs::exists(latest) ? latest : run_checkpoint_path(run_dir, "best"))
              : "no checkpoint was written" +
                    std::string(claim ? ", so the run directory was removed" : "");
      throw UserError("training diverged at step " + std::to_string(step) + " (loss " +
                      std::to_string(value) + "); " + kept +
                      "; lower train.lr or enable train.grad_clip_norm");
    }
    window_loss += value;
    ++window;
    progress.update(step, "loss " + significant_digits(value) + last_validation + last_diagnostics +
                              last_success);
    if (step % log_every == 0 || step == steps) {
      nlohmann::json line = {{"step", step},
                             {"epoch", epoch_of(step)},
                             {"loss", window_loss / window},
                             {"lr", optimizer.lr()},
                             {"it_per_s", progress.rate_per_s(step)},
                             {"elapsed_s", progress.elapsed_s()}};
      for (const auto& [name, term] : loss.terms) line[name] = term.item();
      metrics.append(line.dump() + "\n");
      outcome.final_loss = window_loss / window;
      window_loss = 0;
      window = 0;
    }
    if (validate && ((evaluation->every > 0 && step % evaluation->every == 0) || step == steps)) {
      validate_now(step);
    }
    if (probe && diagnose_every > 0 && (step % diagnose_every == 0 || step == steps)) {
      diagnose_now(step);
    }
    if (rollouts && evaluation->every > 0 && step % evaluation->every == 0 && step != steps) {
      evaluate_now(step);
    }
    if (checkpoint_every > 0 && step % checkpoint_every == 0 && step != steps) {
      state.step = step;
      save_checkpoint(run_checkpoint_path(run_dir, "latest"), hash, policy.network(), ema.get(),
                      optimizer, rng, state);
    }
  }
  if (rollouts && state.step < steps) evaluate_now(steps);
  state.step = steps;
  save_checkpoint(run_checkpoint_path(run_dir, "latest"), hash, policy.network(), ema.get(),
                  optimizer, rng, state);
  save_checkpoint(run_checkpoint_path(run_dir, "final"), hash, policy.network(), ema.get(),
                  optimizer, rng, state);
  outcome.steps = steps;
  outcome.seconds = progress.elapsed_s();
  progress.finish(std::to_string(steps) + " steps, final loss " +
                  significant_digits(outcome.final_loss) + last_validation + last_diagnostics +
                  last_success);
  return outcome;
}

}  // namespace efflow
