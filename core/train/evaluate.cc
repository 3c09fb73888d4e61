#include "efflow/train/evaluate.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <numbers>

#include "efflow/base/atomic_file.h"
#include "efflow/policy/metrics.h"
#include "efflow/registry/schema.h"
#include "efflow/sim/renderer.h"
#include "efflow/tensor/ops.h"
#include "efflow/train/diagnostics.h"
#include "efflow/train/experiment.h"
#include "efflow/train/progress.h"
#include "efflow/train/trainer.h"

namespace efflow {
namespace {

namespace fs = std::filesystem;

ConfigSchema eval_schema() {
  const ToyEvalOptions d;
  ConfigSchema s("what `efflow eval` measures (command-line flags win)");
  s.field({"nfe", ParamType::kIntList, std::vector<int64_t>(d.nfe.begin(), d.nfe.end()),
           "numbers of function evaluations", ParamDomain::between(1, 10000)});
  s.field({"samples", ParamType::kInt, d.samples,
           "samples per NFE, over the evaluation observations", ParamDomain::between(1, 1000000)});
  s.field({"projections", ParamType::kInt, int64_t{d.projections}, "sliced Wasserstein directions",
           ParamDomain::between(1, 100000)});
  s.field({"velocity_nfe", ParamType::kInt, int64_t{d.velocity_nfe},
           "sampling steps of the velocity-change and equivariance measurements",
           ParamDomain::between(1, 10000)});
  s.field({"conditions", ParamType::kInt, d.conditions,
           "evaluation observations (conditional tasks)", ParamDomain::between(1, 100000)});
  s.field({"heldout", ParamType::kInt, d.heldout, "held-out observations (tasks that have them)",
           ParamDomain::between(0, 100000)});
  s.field({"equivariance_group", ParamType::kInt, int64_t{d.equivariance_group},
           "rotations by multiples of 2 pi / N in the equivariance measurement",
           ParamDomain::between(1, 64)});
  s.field({"use_ema", ParamType::kBool, d.use_ema, "evaluate the EMA weights"});
  s.field({"seed", ParamType::kInt, static_cast<int64_t>(d.seed), "seed of the evaluation noise",
           ParamDomain::at_least(0)});
  // Simulated tasks (rollouts).
  const RolloutOptions r;
  s.field({"every", ParamType::kInt, int64_t{0},
           "simulated tasks: training steps between evaluations (rollouts, and the validation "
           "loss on the dataset's mask/valid windows); 0 = only at the end",
           ParamDomain::between(0, 1e9)});
  s.field({"episodes", ParamType::kInt, r.episodes, "simulated tasks: episodes per NFE",
           ParamDomain::between(1, 100000)});
  s.field({"workers", ParamType::kInt, int64_t{1}, "simulated tasks: episode worker threads",
           ParamDomain::between(1, 1024)});
  s.field({"candidates", ParamType::kInt, r.selection.candidates,
           "simulated tasks: candidates per decision (one batched call)",
           ParamDomain::between(1, 1024)});
  s.field({"reset_every", ParamType::kInt, r.selection.reset_every,
           "simulated tasks: a random candidate on the first and every k-th decision",
           ParamDomain::between(1, 1000000)});
  s.field({"max_steps", ParamType::kInt, int64_t{0},
           "simulated tasks: steps per episode; 0 = the task's horizon",
           ParamDomain::between(0, 1000000)});
  s.plugin("extra_sampler", "sampler", false,
           "simulated tasks: a second sampler evaluated after the policy's own, at extra_nfe "
           "(e.g. {type: ddim} for a DDPM-trained policy)");
  s.field({"extra_nfe", ParamType::kIntList, std::vector<int64_t>{},
           "simulated tasks: numbers of function evaluations of extra_sampler",
           ParamDomain::between(1, 10000)});
  s.field({"slow_nfe", ParamType::kInt, int64_t{0},
           "simulated tasks: NFEs of at least this many (any sampler) are evaluated during "
           "training only every slow_every steps, and at the end; 0 = none is slow",
           ParamDomain::between(0, 10000)});
  s.field({"slow_every", ParamType::kInt, int64_t{0},
           "simulated tasks: training steps between evaluations of the slow NFEs (a multiple of "
           "eval.every); 0 = only at the end",
           ParamDomain::between(0, 1e9)});
  return s;
}
EFFLOW_CONFIG_SECTION("eval", eval_schema);

// Observation row i of every key: [1, To, ...].
TensorDict row(const TensorDict& observations, int64_t i) {
  TensorDict out;
  for (const auto& [key, x] : observations) out[key] = slice(x, 0, i, i + 1);
  return out;
}

TensorDict repeat_row(const TensorDict& one, int64_t n) {
  TensorDict out;
  for (const auto& [key, x] : one) {
    Shape shape = x.shape();
    shape[0] = n;
    out[key] = expand(x, shape);
  }
  return out;
}

// [n, Tp, Da] policy samples for one observation row (or unconditional).
Tensor policy_samples(const Policy& policy, const TensorDict& one, int64_t n, int nfe, Rng& rng,
                      SampleTrace* trace = nullptr) {
  return squeeze(policy.sample(repeat_row(one, n), n, nfe, 1, rng, trace), 1);
}

// Mean over observation rows of SW(policy samples | o, ground truth | o).
double mean_sw(const Policy& policy, const ToyTask& task, const TensorDict& observations,
               int64_t rows, int64_t per_row, int nfe, int projections, Rng& rng) {
  double total = 0;
  for (int64_t i = 0; i < rows; ++i) {
    const TensorDict one = observations.empty() ? TensorDict{} : row(observations, i);
    const Tensor generated = policy_samples(policy, one, per_row, nfe, rng);
    const Tensor truth = task.sample_actions(repeat_row(one, per_row), per_row, rng);
    total += sliced_wasserstein(generated, truth, projections, rng);
  }
  return total / static_cast<double>(rows);
}

// Writes one evaluation as RUN_DIR/evals/<name> and as RUN_DIR/eval.json (the latest, which
// `efflow report` and older readers read), each atomically; `j` gets the record's path under
// "file". Returns the text written.
std::string write_evaluation(const std::string& run_dir, nlohmann::json j,
                             const std::string& name) {
  const fs::path dir = fs::path(run_dir) / "evals";
  j["file"] = "evals/" + name;
  const std::string text = j.dump(2);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw UserError(dir.string() + ": cannot create the folder: " + ec.message());
  write_file_atomically((dir / name).string(), text + "\n");
  write_file_atomically((fs::path(run_dir) / "eval.json").string(), text + "\n");
  return text;
}

}  // namespace

std::string evaluation_file_name(const std::string& checkpoint,
                                 const std::vector<std::string>& labels, const std::string& size,
                                 std::optional<uint64_t> other_seed) {
  // Consecutive labels of one sampler share a prefix: nfe1, nfe3, ddim_nfe10 -> nfe1-3_ddim_nfe10.
  std::string name = checkpoint, prefix;
  bool first = true;
  for (const std::string& label : labels) {
    const size_t at = label.rfind("nfe");
    EFFLOW_CHECK(at != std::string::npos) << "rollout label " << label;
    const std::string own = label.substr(0, at + 3), number = label.substr(at + 3);
    if (first || own != prefix) {
      name += "_" + own + number;
      prefix = own;
      first = false;
    } else {
      name += "-" + number;
    }
  }
  name += "_" + size;
  if (other_seed) name += "_seed" + std::to_string(*other_seed);
  return name + ".json";
}

ToyEvalOptions toy_eval_options(const std::string& run_dir) {
  const std::string config_path = run_config_path(run_dir);
  if (!fs::exists(config_path)) {
    throw UserError(run_dir + ": not a run directory (no config.yaml)");
  }
  const Config config = Config::load(config_path);
  const ConfigNode* section = config.find("eval");
  const Params p =
      experiment_schema().sections().at("eval").params(section ? *section : ConfigNode());
  ToyEvalOptions o;
  o.nfe.clear();
  for (int64_t n : p.get_int_list("nfe")) o.nfe.push_back(static_cast<int>(n));
  o.samples = p.get_int("samples");
  o.projections = static_cast<int>(p.get_int("projections"));
  o.velocity_nfe = static_cast<int>(p.get_int("velocity_nfe"));
  o.conditions = p.get_int("conditions");
  o.heldout = p.get_int("heldout");
  o.equivariance_group = static_cast<int>(p.get_int("equivariance_group"));
  o.use_ema = p.get_bool("use_ema");
  o.seed = static_cast<uint64_t>(p.get_int("seed"));
  return o;
}

ToyEvalResult evaluate_toy_run(const std::string& run_dir, const Registry& registry,
                               const ToyEvalOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  const std::string config_path = run_config_path(run_dir);
  if (!fs::exists(config_path)) {
    throw UserError(run_dir + ": not a run directory (no config.yaml)");
  }
  const std::string checkpoint = run_checkpoint_path(run_dir, "final");
  if (!fs::exists(checkpoint)) {
    throw UserError(run_dir + ": no checkpoints/final.h5 (did the training finish?)");
  }
  const Config config = Config::load(config_path);
  validate_experiment(config, registry, {.require_data = true, .build_on_data = false});
  Experiment e = build_experiment(config, registry, 0);
  if (!e.is_toy()) {
    throw UserError(run_dir + ": a run of simulated task '" + e.task_name +
                    "' is evaluated by rollouts (efflow eval RUN_DIR --episodes N)");
  }
  load_policy_weights(checkpoint, config, registry, e.policy->network(), options.use_ema);
  const Policy& policy = *e.policy;
  const ToyTask& task = *e.toy_task;

  ToyEvalResult result;
  result.task = e.task_name;
  result.objective = e.objective_name;
  result.nfe = options.nfe;
  Rng rng(options.seed);
  const bool conditional = !policy.shapes().observations.empty();
  const int64_t rows = conditional ? options.conditions : 1;
  const int64_t per_row = std::max<int64_t>(2, options.samples / rows);
  const TensorDict eval_obs = task.evaluation_observations(rows, rng);
  for (int nfe : options.nfe) {
    result.sliced_wasserstein.push_back(
        mean_sw(policy, task, eval_obs, rows, per_row, nfe, options.projections, rng));
  }

  SampleTrace trace;
  const TensorDict first = conditional ? row(eval_obs, 0) : TensorDict{};
  policy_samples(policy, first, per_row, options.velocity_nfe, rng, &trace);
  result.velocity_change = mean_velocity_change(trace);

  const TensorDict heldout = task.heldout_observations(options.heldout, rng);
  if (!heldout.empty()) {
    std::vector<double> sw;
    for (int nfe : options.nfe) {
      sw.push_back(
          mean_sw(policy, task, heldout, options.heldout, per_row, nfe, options.projections, rng));
    }
    result.heldout_sw = sw;
    for (double d : task.heldout_orbit_distance_rad(options.heldout)) {
      result.heldout_orbit_distance_deg.push_back(d * 180 / std::numbers::pi);
    }
    result.heldout_group_order = task.heldout_group_order();
  }
  for (const Tensor& p : e.policy->network().parameters()) result.parameters += p.numel();
  if (task.rotatable() && conditional) {
    // Worst over g of SW(samples | g o, g samples | o): zero for an equivariant policy.
    const TensorDict o = heldout.empty() ? first : row(heldout, 0);
    const Tensor base = policy_samples(policy, o, per_row, options.velocity_nfe, rng);
    double worst = 0;
    for (int k = 1; k < options.equivariance_group; ++k) {
      const double angle = 2 * std::numbers::pi * k / options.equivariance_group;
      const Tensor rotated_obs_samples = policy_samples(policy, task.rotate_observations(o, angle),
                                                        per_row, options.velocity_nfe, rng);
      worst =
          std::max(worst, sliced_wasserstein(rotated_obs_samples, task.rotate_actions(base, angle),
                                             options.projections, rng));
    }
    result.equivariance_sw = worst;
  }
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  std::vector<std::string> labels;
  for (int nfe : options.nfe) labels.push_back("nfe" + std::to_string(nfe));
  write_evaluation(run_dir, nlohmann::json::parse(toy_eval_json(result)),
                   evaluation_file_name(options.use_ema ? "final" : "final-raw", labels,
                                        "samples" + std::to_string(options.samples),
                                        options.seed == toy_eval_options(run_dir).seed
                                            ? std::nullopt
                                            : std::optional<uint64_t>(options.seed)));
  return result;
}

void check_eval_schedule(const Config& config) {
  const ConfigNode* section = config.find("eval");
  if (!section) return;
  const Params p = experiment_schema().sections().at("eval").params(*section);
  // Rollouts need an NFE to run at (the first also picks best.h5); an empty list would only
  // fail in the final evaluation, after the whole training.
  if (p.get_int_list("nfe").empty()) section->at("nfe").fail("expected at least one NFE");
  const int64_t every = p.get_int("every"), slow_every = p.get_int("slow_every");
  const int slow_nfe = static_cast<int>(p.get_int("slow_nfe"));
  if (slow_every > 0 && (every == 0 || slow_every % every != 0)) {
    section->at("slow_every")
        .fail("expected a multiple of eval.every (" + std::to_string(every) +
              "), so that the slow NFEs run at evaluations that happen");
  }
  if (slow_nfe <= 0 || every == 0) return;
  bool any_fast = false;
  for (int64_t n : p.get_int_list("nfe")) any_fast = any_fast || n < slow_nfe;
  if (section->find("extra_sampler")) {
    for (int64_t n : p.get_int_list("extra_nfe")) any_fast = any_fast || n < slow_nfe;
  }
  if (!any_fast) {
    section->at("slow_nfe")
        .fail(
            "every NFE of eval.nfe and eval.extra_nfe is slow at this value, so the evaluations "
            "between eval.slow_every would run nothing: raise it, or set eval.every to slow_every");
  }
}

SimEvaluation sim_evaluation(const Config& config, const Experiment& experiment) {
  EFFLOW_CHECK(!experiment.is_toy()) << "sim_evaluation of a toy experiment";
  const ConfigNode* section = config.find("eval");
  const Params p =
      experiment_schema().sections().at("eval").params(section ? *section : ConfigNode());
  SimEvaluation e;
  e.every = p.get_int("every");
  e.options.variant = experiment.variant;
  e.options.episodes = p.get_int("episodes");
  e.options.seed = static_cast<uint64_t>(p.get_int("seed"));
  e.options.nfe.clear();
  for (int64_t n : p.get_int_list("nfe")) e.options.nfe.push_back(static_cast<int>(n));
  e.options.workers = static_cast<int>(p.get_int("workers"));
  e.options.max_steps = static_cast<int>(p.get_int("max_steps"));
  CandidateSelectionOptions& sel = e.options.selection;
  sel.candidates = p.get_int("candidates");
  sel.reset_every = p.get_int("reset_every");
  const PolicyShapes& shapes = experiment.data->shapes();
  // Executed steps [To - 1, To - 1 + Ta) of the prediction (the reference's [1, 9) for To = 2):
  // the prediction starts at the oldest observation of the history.
  const int64_t ta = experiment.action_steps;
  sel.execute_from = shapes.obs_horizon - 1;
  sel.execute = ta;
  sel.overlap_from = ta;
  sel.overlap = std::min<int64_t>(ta, shapes.horizon - ta);
  with_block_context(section ? *section : config.root(), [&] { sel.check(shapes.horizon); });
  const Registry* registry = &Registry::global();
  if (const ConfigNode* extra = section ? section->find("extra_sampler") : nullptr) {
    e.extra_sampler = create_plugin<Sampler>(*registry, *extra, &e.extra_sampler_label);
    e.extra_sampler_type = extra->at("type").as_string();
    for (int64_t n : p.get_int_list("extra_nfe")) e.extra_nfe.push_back(static_cast<int>(n));
    if (e.extra_nfe.empty()) section->at("extra_nfe").fail("expected the NFEs of extra_sampler");
  } else if (!p.get_int_list("extra_nfe").empty()) {
    section->at("extra_nfe").fail("given without eval.extra_sampler");
  }
  check_eval_schedule(config);
  e.slow_nfe = static_cast<int>(p.get_int("slow_nfe"));
  e.slow_every = p.get_int("slow_every");
  e.features = experiment.data->observation_features();
  // Up to 64 windows spread evenly over the training rows (the same ones at every evaluation),
  // at eval.velocity_nfe steps or along the first evaluated chain when it is longer (DDPM's
  // sampler runs its whole chain of 100 and refuses other counts).
  e.velocity_nfe = static_cast<int>(p.get_int("velocity_nfe"));
  if (!e.options.nfe.empty()) e.velocity_nfe = std::max(e.velocity_nfe, e.options.nfe.front());
  const int64_t rows = experiment.data->size(), windows = std::min<int64_t>(64, rows);
  std::vector<int64_t> index(windows);
  for (int64_t i = 0; i < windows; ++i) index[i] = i * rows / windows;
  if (windows > 0) e.velocity_observations = experiment.data->rows(index).observations;
  // A data-only experiment has no simulator: no rollouts (make_task stays empty).
  if (!experiment.data_only) {
    const Config copy = config;
    e.make_task = [registry, copy] { return make_sim_task(copy, *registry); };
  }
  return e;
}

bool SimEvaluation::runs_nfe(int nfe, std::optional<int64_t> step) const {
  if (!step || slow_nfe <= 0 || nfe < slow_nfe) return true;
  return slow_every > 0 && *step % slow_every == 0;
}

std::vector<RolloutResult> SimEvaluation::run(const Policy& policy,
                                              std::optional<int64_t> step) const {
  auto due = [&](const std::vector<int>& all) {
    std::vector<int> kept;
    for (int n : all) {
      if (runs_nfe(n, step)) kept.push_back(n);
    }
    return kept;
  };
  std::vector<RolloutResult> results;
  RolloutOptions own = options;
  own.nfe = due(options.nfe);
  if (!own.nfe.empty()) results = run_rollouts(policy, features, make_task, own);
  RolloutOptions extra = options;
  extra.nfe = due(extra_nfe);
  if (extra_sampler && !extra.nfe.empty()) {
    for (RolloutResult& r : run_rollouts(policy.with_sampler(extra_sampler, extra_sampler_label),
                                         features, make_task, extra)) {
      r.sampler = extra_sampler_type;
      results.push_back(std::move(r));
    }
  }
  return results;
}

double SimEvaluation::velocity_change(const Policy& policy) const {
  if (velocity_nfe < 2 || velocity_observations.empty()) return std::nan("");
  const int64_t windows = velocity_observations.begin()->second.size(0);
  // Its own noise stream: measuring must not move the trainer's RNG (exact resume).
  Rng rng(options.seed);
  SampleTrace trace;
  policy.sample(velocity_observations, windows, velocity_nfe, 1, rng, &trace);
  return mean_velocity_change(trace);
}

std::string rollout_summary_text(const std::vector<RolloutResult>& results) {
  nlohmann::json j = nlohmann::json::object();
  for (const RolloutResult& r : results) {
    j["success_" + rollout_label(r)] = r.success_rate;
    j["score_" + rollout_label(r)] = r.score;
    j["decision_ms_" + rollout_label(r)] = r.decision_ms_median;
  }
  return j.dump();
}

std::string rollout_success_summary(const std::vector<RolloutResult>& results) {
  std::string out;
  for (const RolloutResult& r : results) {
    char rate[16];
    std::snprintf(rate, sizeof rate, "%.2f", r.success_rate);
    out += (out.empty() ? "success " : ", ") + rollout_label(r) + " " + rate;
  }
  return out;
}

namespace {

// The camera views side by side, each labelled with its camera's name, with a coloured frame
// once the outcome is known (green: success, red: failure).
Image outcome_frame(const Task& task, int size, std::optional<bool> outcome) {
  std::vector<Image> views;
  for (const std::string& camera : task.cameras()) {
    views.push_back(task.render(camera, size, size));
    sim::draw_label(views.back(), camera);
  }
  Image frame = sim::hconcat(views);
  if (outcome) {
    const uint8_t colour[3] = {static_cast<uint8_t>(*outcome ? 40 : 220),
                               static_cast<uint8_t>(*outcome ? 200 : 40), 40};
    const int border = std::max(2, size / 32);
    for (int y = 0; y < frame.height; ++y) {
      for (int x = 0; x < frame.width; ++x) {
        if (x >= border && x < frame.width - border && y >= border && y < frame.height - border)
          continue;
        for (int c = 0; c < 3; ++c) frame.rgb[(y * frame.width + x) * 3 + c] = colour[c];
      }
    }
  }
  return frame;
}

}  // namespace

namespace {

// A simulated run's config and experiment with the weights of checkpoints/<tag>.h5 loaded.
struct LoadedSimRun {
  Config config;
  Experiment experiment;
};

LoadedSimRun load_sim_run(const std::string& run_dir, const Registry& registry,
                          const std::string& tag) {
  const std::string config_path = run_config_path(run_dir);
  if (!fs::exists(config_path)) {
    throw UserError(run_dir + ": not a run directory (no config.yaml)");
  }
  if (tag != "best" && tag != "final" && tag != "latest") {
    throw UserError("--checkpoint: expected best, final or latest, got '" + tag + "'");
  }
  const std::string checkpoint = run_checkpoint_path(run_dir, tag);
  if (!fs::exists(checkpoint)) {
    throw UserError(checkpoint + ": no such checkpoint (did the training finish?)");
  }
  LoadedSimRun run{Config::load(config_path), {}};
  validate_experiment(run.config, registry, {.require_data = true, .build_on_data = false});
  run.experiment = build_experiment(run.config, registry, 0);
  if (run.experiment.is_toy()) {
    throw UserError(run_dir +
                    ": a toy run is evaluated by its distribution metrics (efflow eval "
                    "RUN_DIR --nfe ...), not rollouts");
  }
  load_policy_weights(checkpoint, run.config, registry, run.experiment.policy->network());
  return run;
}

// The bundle of a loaded run: what efflow export writes and what efflow eval acts through.
PolicyBundle run_bundle(const LoadedSimRun& run, const SimEvaluation& evaluation,
                        const std::string& run_dir, const std::string& checkpoint) {
  DecisionSpec decision{evaluation.features, evaluation.options.selection};
  decision.selection.nfe = evaluation.options.nfe.empty() ? 1 : evaluation.options.nfe.front();
  return make_policy_bundle(*run.experiment.policy, run.config.at("policy"), std::move(decision),
                            config_hash(run.config),
                            run_dir + " checkpoints/" + checkpoint + ".h5");
}

}  // namespace

PolicyBundle export_sim_run(const std::string& run_dir, const Registry& registry,
                            const std::string& checkpoint) {
  const LoadedSimRun run = load_sim_run(run_dir, registry, checkpoint);
  return run_bundle(run, sim_evaluation(run.config, run.experiment), run_dir, checkpoint);
}

RuntimeRecording record_runtime_episode(const std::string& run_dir, const Registry& registry,
                                        const PolicyBundle& bundle, int steps) {
  if (steps < 1) throw UserError("--recording-steps: expected >= 1, got " + std::to_string(steps));
  const Config config = Config::load(run_config_path(run_dir));
  if (is_data_only_experiment(config)) {
    throw UserError("--recording: " + run_dir +
                    " is a data-only run (no task: block), with no simulator to record in");
  }
  const LoadedPolicy loaded = load_policy_bundle(bundle, registry);
  DecisionRuntime runtime(*loaded.policy, loaded.decision);
  std::string inputs;
  for (const ObservationFeature& f : runtime.features()) {
    if (f.image) throw UserError("--recording: '" + f.key + "' is a camera; recordings are text");
    inputs += " " + f.key;
  }
  const std::shared_ptr<Task> task = make_sim_task(config, registry);
  const Params p = experiment_schema().sections().at("eval").params(
      config.find("eval") ? *config.find("eval") : ConfigNode());
  const std::string variant = sim_variant(config, *task);
  const uint64_t seed = evaluation_episode_seed(static_cast<uint64_t>(p.get_int("seed")), 0);
  task->reset(seed, variant);
  runtime.reset(0);
  RuntimeRecording r;
  char number[32];
  r.observations = "# " + task->name() + " " + variant + " from seed " + std::to_string(seed) +
                   ", runtime seed 0; inputs:" + inputs + "\n";
  for (int step = 0; step < steps; ++step) {
    const ObservationDict observation = task->observe(false);
    bool first = true;
    for (const ObservationFeature& f : runtime.features()) {
      for (float v : observation.at(f.key).f32) {
        std::snprintf(number, sizeof number, first ? "%.9g" : " %.9g", static_cast<double>(v));
        r.observations += number;
        first = false;
      }
    }
    r.observations += "\n";
    const std::span<const double> action = runtime.act(observation);
    for (size_t d = 0; d < action.size(); ++d) {
      std::snprintf(number, sizeof number, d ? " %.17g" : "%.17g", action[d]);
      r.actions += number;
    }
    r.actions += "\n";
    task->step(action);
  }
  return r;
}

std::string diagnose_sim_run(const std::string& run_dir, const Registry& registry,
                             const std::string& checkpoint, const std::vector<int>& nfe) {
  const auto start = std::chrono::steady_clock::now();
  const LoadedSimRun run = load_sim_run(run_dir, registry, checkpoint);
  const SimEvaluation evaluation = sim_evaluation(run.config, run.experiment);
  OneStepProbeOptions options;
  options.nfe = nfe.empty() ? evaluation.options.nfe : nfe;
  options.seed = evaluation.options.seed;
  const OneStepProbe probe(*build_held_out_data(run.config, registry), options);
  const OneStepDiagnostics d = probe.measure(*run.experiment.policy);
  const nlohmann::json j = {
      {"task", run.experiment.task_name},
      {"variant", run.experiment.variant},
      {"objective", run.experiment.objective_name},
      {"checkpoint", checkpoint},
      {"windows", probe.windows()},
      {"draws", options.draws},
      {"diagnostics", nlohmann::json::parse(one_step_diagnostics_json(d))},
      {"seconds", std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count()}};
  return j.dump(2);
}

std::string evaluate_sim_run(const std::string& run_dir, const Registry& registry,
                             const SimEvalOverrides& overrides) {
  LoadedSimRun run = load_sim_run(run_dir, registry, overrides.checkpoint);
  const Config& config = run.config;
  Experiment& e = run.experiment;
  if (e.data_only) {
    throw UserError(run_dir +
                    ": a data-only run (no task: block) has no simulator to roll out in; it is "
                    "evaluated offline during training (validation loss and the NFE action "
                    "errors on mask/valid in metrics.jsonl; efflow diagnose RUN_DIR measures them "
                    "again) and acts in your own loop through efflow export");
  }
  SimEvaluation evaluation = sim_evaluation(config, e);
  // The rollouts act through the run's policy bundle, as exported (efflow export), so that an
  // evaluation measures what a deployed bundle does.
  e.policy =
      load_policy_bundle(run_bundle(run, evaluation, run_dir, overrides.checkpoint), registry)
          .policy;
  if (overrides.episodes > 0) evaluation.options.episodes = overrides.episodes;
  std::optional<Policy> swapped;
  if (!overrides.sampler.empty()) {
    ConfigNode block = ConfigNode::map();
    block.set("type", ConfigNode::from_string(overrides.sampler));
    try {
      std::string label;
      std::shared_ptr<Sampler> sampler = create_plugin<Sampler>(registry, block, &label);
      swapped = e.policy->with_sampler(std::move(sampler), std::move(label));
    } catch (const UserError& error) {
      throw UserError(std::string("--sampler: ") + error.what());
    }
  }
  const Policy& policy = swapped ? *swapped : *e.policy;
  if (!overrides.nfe.empty() || swapped) evaluation.extra_sampler.reset();
  if (!overrides.nfe.empty()) evaluation.options.nfe = overrides.nfe;
  const uint64_t run_seed = evaluation.options.seed;
  if (overrides.seed) evaluation.options.seed = *overrides.seed;
  if (overrides.workers > 0) evaluation.options.workers = overrides.workers;
  evaluation.options.stop = overrides.stop;

  // Videos of the first episodes of every NFE, written by the worker that runs them and
  // published together once every NFE is done, so that a signal or an error leaves none of this
  // evaluation's. Named by NFE (and sampler), episode and outcome: nfe3_episode0_success.mp4.
  struct EpisodeVideo {
    std::unique_ptr<sim::VideoWriter> writer;
    std::string stem;  // "<label>_episode<k>"
    bool success = false;
  };
  std::vector<std::unique_ptr<EpisodeVideo>> videos;  // every NFE's, in order
  std::map<int64_t, EpisodeVideo*> current_videos;    // this NFE's, by episode
  std::mutex video_mutex;
  std::string current_label;  // rollout_label of the NFE running
  if (!overrides.video_dir.empty()) {
    if (overrides.video_size < 1 || overrides.video_size > 4096) {
      throw UserError("--video-size: expected 1 to 4096 pixels, got " +
                      std::to_string(overrides.video_size));
    }
    std::error_code ec;
    fs::create_directories(overrides.video_dir, ec);
    if (ec) throw UserError(overrides.video_dir + ": cannot create the video folder");
    evaluation.options.on_step = [&](int64_t episode, const Task& task, bool done) {
      if (episode >= overrides.videos) return;
      const std::optional<bool> outcome = done ? std::optional(task.success()) : std::nullopt;
      const Image frame = outcome_frame(task, overrides.video_size, outcome);
      EpisodeVideo* video;
      {
        std::lock_guard<std::mutex> lock(video_mutex);
        EpisodeVideo*& slot = current_videos[episode];
        if (!slot) {
          videos.push_back(std::make_unique<EpisodeVideo>());
          slot = videos.back().get();
          slot->stem = current_label + "_episode" + std::to_string(episode);
        }
        video = slot;
      }
      if (!video->writer) {
        const std::string path = (fs::path(overrides.video_dir) / (video->stem + ".mp4")).string();
        video->writer =
            std::make_unique<sim::VideoWriter>(path, frame.width, frame.height, task.control_hz());
      }
      if (outcome) video->success = *outcome;
      for (int repeat = 0; repeat < (done ? 20 : 1); ++repeat) video->writer->write(frame);
    };
  }
  // One evaluation per NFE (and sampler), each with its own videos.
  std::vector<RolloutResult> results;
  auto run_one = [&](const Policy& p, int nfe, const std::string& sampler_type) {
    RolloutOptions one = evaluation.options;
    one.nfe = {nfe};
    RolloutResult label_of;
    label_of.nfe = nfe;
    label_of.sampler = sampler_type;
    current_label = rollout_label(label_of);
    current_videos.clear();
    // Episodes done of this NFE, with the running success rate and an ETA.
    ProgressBar progress("eval " + e.task_name + " " + e.variant + " " +
                             (sampler_type.empty() ? "" : sampler_type + " ") + "NFE " +
                             std::to_string(nfe),
                         one.episodes, std::max<int64_t>(1, one.episodes / 5));
    one.on_episode = [&](int64_t finished, int64_t successes) {
      char status[64];
      std::snprintf(status, sizeof status, "episodes, success %.2f",
                    static_cast<double>(successes) / static_cast<double>(finished));
      progress.update(finished, status);
    };
    RolloutResult r = run_rollouts(p, evaluation.features, evaluation.make_task, one).front();
    char done[64];
    std::snprintf(done, sizeof done, "success %.2f", r.success_rate);
    progress.finish(done);
    r.sampler = sampler_type;
    results.push_back(std::move(r));
  };
  for (int nfe : evaluation.options.nfe) run_one(policy, nfe, overrides.sampler);
  if (evaluation.extra_sampler) {
    const Policy extra =
        e.policy->with_sampler(evaluation.extra_sampler, evaluation.extra_sampler_label);
    for (int nfe : evaluation.extra_nfe) run_one(extra, nfe, evaluation.extra_sampler_type);
  }
  nlohmann::json j = {{"task", e.task_name},
                      {"variant", e.variant},
                      {"objective", e.objective_name},
                      {"checkpoint", overrides.checkpoint},
                      {"episodes", evaluation.options.episodes},
                      {"seed_base", evaluation_episode_seed(evaluation.options.seed, 0)}};
  nlohmann::json per_nfe = nlohmann::json::array();
  auto errors = [](const std::vector<std::pair<std::string, double>>& named) {
    nlohmann::json j = nlohmann::json::object();
    for (const auto& [name, value] : named) j[name] = value;
    return j;
  };
  for (const RolloutResult& r : results) {
    nlohmann::json episodes = nlohmann::json::array();
    for (const EpisodeOutcome& o : r.episodes) {
      nlohmann::json episode = {{"seed", o.seed},
                                {"success", o.success},
                                {"steps", o.steps},
                                {"best_reward", o.best_reward}};
      if (!o.final_errors.empty()) {
        episode["final_errors"] = errors(o.final_errors);
        episode["best_errors"] = errors(o.best_errors);
      }
      episodes.push_back(std::move(episode));
    }
    per_nfe.push_back({{"nfe", r.nfe},
                       {"sampler", r.sampler.empty() ? e.sampler_name : r.sampler},
                       {"label", rollout_label(r)},
                       {"success_rate", r.success_rate},
                       {"score", r.score},
                       {"decision_ms_mean", r.decision_ms_mean},
                       {"decision_ms_median", r.decision_ms_median},
                       {"decision_ms_p99", r.decision_ms_p99},
                       {"episodes", episodes}});
  }
  j["results"] = per_nfe;
  const double velocity_change = evaluation.velocity_change(policy);
  j["velocity_nfe"] = evaluation.velocity_nfe;
  j["velocity_change"] = std::isfinite(velocity_change) ? nlohmann::json(velocity_change) : nullptr;
  if (!overrides.video_dir.empty()) {
    j["video_dir"] = overrides.video_dir;
    nlohmann::json files = nlohmann::json::array();
    for (const auto& video : videos) {
      const std::string name = video->stem + (video->success ? "_success" : "_failure") + ".mp4";
      video->writer->close((fs::path(overrides.video_dir) / name).string());
      files.push_back(name);
    }
    j["videos"] = files;
  }
  std::vector<std::string> labels;
  for (const RolloutResult& r : results) labels.push_back(rollout_label(r));
  return write_evaluation(
      run_dir, j,
      evaluation_file_name(
          overrides.checkpoint, labels, "ep" + std::to_string(evaluation.options.episodes),
          evaluation.options.seed == run_seed ? std::nullopt
                                              : std::optional<uint64_t>(evaluation.options.seed)));
}

std::string toy_eval_json(const ToyEvalResult& r) {
  nlohmann::json j = {{"task", r.task},
                      {"objective", r.objective},
                      {"nfe", r.nfe},
                      {"sliced_wasserstein", r.sliced_wasserstein},
                      {"velocity_change", r.velocity_change},
                      {"equivariance_sw", nullptr},
                      {"heldout_sw", nullptr},
                      {"seconds", r.seconds}};
  if (r.equivariance_sw) j["equivariance_sw"] = *r.equivariance_sw;
  if (r.heldout_sw) {
    j["heldout_sw"] = *r.heldout_sw;
    j["heldout_orbit_distance_deg"] = r.heldout_orbit_distance_deg;
    j["heldout_group_order"] = r.heldout_group_order;
  }
  j["parameters"] = r.parameters;
  return j.dump(2);
}

}  // namespace efflow
