#include "efflow/train/experiment.h"

#include <algorithm>
#include <filesystem>
#include <map>
#include <mutex>

#include "efflow/policy/pose.h"
#include "efflow/registry/schema.h"
#include "efflow/runtime/bundle.h"
#include "efflow/train/evaluate.h"
#include "efflow/train/trainer.h"

namespace efflow {
namespace {

ConfigSchema policy_schema() {
  ConfigSchema s("the policy: one plugin per role");
  s.plugin("encoder", "encoder", true, "observation history -> condition");
  s.plugin("velocity_field", "velocity_field", true, "the network u(x, t, condition)");
  s.plugin("objective", "objective", true, "training loss");
  s.plugin("sampler", "sampler", false, "inference; default: the objective's");
  const FieldPrediction defaults;
  s.field({"prediction", ParamType::kString, to_string(defaults.target),
           "what the field's network predicts: 'velocity' (the paper's) or 'clean_action' (the "
           "velocity is then (F - x) / max(1 - t, prediction_clamp); flow objectives only)",
           ParamDomain::one_of({"velocity", "clean_action"})});
  s.field({"prediction_clamp", ParamType::kDouble, defaults.clamp,
           "clean_action: the smallest 1 - t divided by", ParamDomain::above(0.0).and_below(1.0)});
  return s;
}

FieldPrediction field_prediction(const ConfigNode& policy) {
  const Params p = experiment_schema().sections().at("policy").params(policy);
  FieldPrediction prediction;
  prediction.target = prediction_target_from_string(p.get_string("prediction"));
  prediction.clamp = p.get_double("prediction_clamp");
  return prediction;
}

ConfigSchema data_schema() {
  const DemoDataOptions d;
  ConfigSchema s("demonstrations of a simulated task (robomimic-layout HDF5)");
  s.field({"path", ParamType::kString, std::string(), "dataset file (efflow collect writes one)"});
  s.field({"demos", ParamType::kInt, d.demos, "train on the first N demos of mask/train; 0 = all",
           ParamDomain::between(0, 10000000)});
  s.field({"obs_keys", ParamType::kStringList, std::vector<std::string>{},
           "low-dim observation keys (robomimic names; quaternions become rotation rows)"});
  s.field({"cameras", ParamType::kStringList, std::vector<std::string>{},
           "image observations: cameras of the task whose obs/<camera>_image the dataset holds "
           "(efflow collect --images)"});
  s.field({"image_crop", ParamType::kInt, d.image_crop,
           "square patch cut from each image (random when training, centred when evaluating, "
           "as Diffusion Policy); 0 = the whole image",
           ParamDomain::between(0, 4096)});
  s.field({"rotation_augmentation", ParamType::kBool, d.rotation_augmentation,
           "turn each training window about z by a random angle: observations and actions by "
           "their symmetry, the images of data.rotated_cameras about their centre"});
  s.field({"rotated_cameras", ParamType::kStringList, std::vector<std::string>{},
           "cameras whose images turn with the scene under rotation_augmentation (e.g. "
           "[birdview]; the eye-in-hand view does not)"});
  s.field({"obs_horizon", ParamType::kInt, d.obs_horizon, "observation history To",
           ParamDomain::between(1, 1000)});
  s.field(
      {"horizon", ParamType::kInt, d.horizon, "predicted steps Tp", ParamDomain::between(1, 1000)});
  s.field({"action_steps", ParamType::kInt, d.action_steps, "executed steps Ta per decision",
           ParamDomain::between(1, 1000)});
  s.free_form("symmetry",
              "data-only experiments (no task: block): how each key of obs_keys turns with the "
              "scene, {key: position | quaternion | planar_points | invariant | not_equivariant}");
  return s;
}

ConfigSchema top_schema() {
  ConfigSchema s;
  // The name becomes a folder below runs/: one path component, never a way out of runs/.
  s.field({"name", ParamType::kString, std::string("run"), "run name: runs/<name>/<timestamp>"},
          path_component_problem);
  // The task block names a plugin of kind toy_task or task: checked by validate_experiment.
  // Without one the experiment is data-only: it trains on data.path, declared by data.symmetry.
  s.free_form("task",
              "{type: <toy_task or task plugin>, [variant: D1], ...parameters}; leave "
              "it out for a data-only experiment");
  s.section("data", data_schema());
  s.section("policy", policy_schema());
  return s;
}

EFFLOW_CONFIG_SECTION("", top_schema);

bool has_task(const Config& config) { return config.find("task") != nullptr; }

const ConfigNode& task_block(const Config& config) {
  const ConfigNode& block = config.at("task");
  if (!block.is_map()) block.fail("expected a map {type: <task>, ...}");
  return block;
}

// The task block as the plugin sees it: without efflow's own `variant` key.
ConfigNode plugin_block(const ConfigNode& block) {
  ConfigNode copy = block;
  copy.erase("variant");
  return copy;
}

PolicyComponents policy_components(const Config& config, const Registry& registry) {
  const ConfigNode& policy = config.at("policy");
  return create_policy_components(policy, field_prediction(policy), registry);
}

DemoDataOptions demo_options(const Config& config) {
  const ConfigNode* section = config.find("data");
  const Params p =
      experiment_schema().sections().at("data").params(section ? *section : ConfigNode());
  DemoDataOptions o;
  o.path = p.get_string("path");
  o.demos = p.get_int("demos");
  o.obs_keys = p.get_string_list("obs_keys");
  o.cameras = p.get_string_list("cameras");
  o.image_crop = p.get_int("image_crop");
  o.rotation_augmentation = p.get_bool("rotation_augmentation");
  o.rotated_cameras = p.get_string_list("rotated_cameras");
  o.obs_horizon = p.get_int("obs_horizon");
  o.horizon = p.get_int("horizon");
  o.action_steps = p.get_int("action_steps");
  const ConfigNode& where = section            ? *section
                            : has_task(config) ? task_block(config)
                                               : config.root();
  if (o.path.empty()) {
    where.fail(has_task(config)
                   ? "a simulated task trains from demonstrations: set data.path (efflow collect "
                     "writes a dataset)"
                   : "a data-only experiment (no task: block) trains on data.path: set it to a "
                     "robomimic-layout dataset");
  }
  if (o.obs_keys.empty() && o.cameras.empty()) {
    where.fail("data.obs_keys: expected at least one key (or a camera in data.cameras)");
  }
  return o;
}

// The names data.symmetry takes, one per ObservationSymmetry.
const std::vector<std::pair<std::string, ObservationSymmetry>>& symmetry_names() {
  static const std::vector<std::pair<std::string, ObservationSymmetry>> names = {
      {"position", ObservationSymmetry::kPosition},
      {"quaternion", ObservationSymmetry::kQuaternion},
      {"planar_points", ObservationSymmetry::kPlanarPoints},
      {"invariant", ObservationSymmetry::kInvariant},
      {"not_equivariant", ObservationSymmetry::kNotEquivariant}};
  return names;
}

// A data-only experiment's task, as its config declares it: every key of data.obs_keys with
// its symmetry in data.symmetry, 7-D actions (position, axis-angle, gripper: robomimic's),
// low-dim observations only.
TaskDeclaration data_only_declaration(const Config& config, const DemoDataOptions& options) {
  const ConfigNode& data = config.at("data");
  if (!options.cameras.empty()) {
    data.at("cameras").fail(
        "a data-only experiment (no task: block) takes low-dim observations only: image "
        "observations need a task that declares its cameras");
  }
  const ConfigNode* declared = data.find("symmetry");
  std::string names;
  for (const auto& [name, symmetry] : symmetry_names())
    names += (names.empty() ? "" : " | ") + name;
  if (!declared || !declared->is_map()) {
    (declared ? *declared : data)
        .fail(
            "a data-only experiment (no task: block) declares how each observation turns "
            "with the scene: data.symmetry: {<key>: " +
            names + ", ...}");
  }
  TaskDeclaration task;
  task.name = "data-only";
  task.action_dim = kTaskActionDim;
  for (const std::string& key : declared->keys()) {
    // Keys beyond data.obs_keys are allowed, as a task declares more observations than a
    // policy takes: the declaration is of the dataset (and overrides merge into it).
    const ConfigNode& value = declared->at(key);
    const std::string name = value.is_scalar() ? value.as_string() : std::string();
    auto it = std::find_if(symmetry_names().begin(), symmetry_names().end(),
                           [&](const auto& entry) { return entry.first == name; });
    if (it == symmetry_names().end()) value.fail("expected one of " + names);
    task.observation_symmetry[key] = it->second;
  }
  for (const std::string& key : options.obs_keys) {
    if (!task.observation_symmetry.count(key)) {
      declared->fail("no symmetry for data.obs_keys entry '" + key + "' (expected " + names + ")");
    }
  }
  return task;
}

}  // namespace

std::string sim_variant(const Config& config, const Task& task) {
  const ConfigNode& block = task_block(config);
  const ConfigNode* v = block.find("variant");
  const std::vector<std::string> variants = task.variants();
  std::string all;
  for (const auto& name : variants) all += (all.empty() ? "" : ", ") + name;
  if (!v) block.fail("a simulated task needs `variant:` (one of " + all + ")");
  if (std::find(variants.begin(), variants.end(), v->as_string()) == variants.end()) {
    v->fail("task '" + task.name() + "' has no variant '" + v->as_string() + "' (expected one of " +
            all + ")");
  }
  return v->as_string();
}

// What can be known of the policy block without data: the objective's options against the run's
// length and the prediction target against the objective.
void check_policy_options(const Config& config, const Registry& registry) {
  const ConfigNode& policy = config.at("policy");
  const ConfigNode& block = policy.at("objective");
  const auto objective = create_plugin<Objective>(registry, block);
  const ConfigNode* train = config.find("train");
  const int64_t steps = experiment_schema()
                            .sections()
                            .at("train")
                            .params(train ? *train : ConfigNode())
                            .get_int("steps");
  with_block_context(block, [&] { objective->check_run_length(steps); });
  if (field_prediction(policy).target == PredictionTarget::kCleanAction &&
      !objective->supports_clean_action_prediction()) {
    policy.at("prediction")
        .fail(clean_action_requirement() + "; objective '" + block.at("type").as_string() +
              "' is not one");
  }
}

namespace {

// What the data source needs to know of the experiment's task: the simulated task's own
// declaration, or a data-only experiment's data.symmetry.
TaskDeclaration task_declaration(const Config& config, const Registry& registry,
                                 const DemoDataOptions& options) {
  if (!has_task(config)) return data_only_declaration(config, options);
  return declaration_of(*make_sim_task(config, registry));
}

// The demonstrations of `options` for the config's task; errors name the data section.
std::unique_ptr<DataSource> demo_data_source(const Config& config, const DemoDataOptions& options,
                                             const TaskDeclaration& task) {
  const ConfigNode* section = config.find("data");
  return with_block_context(section ? *section : task_block(config),
                            [&] { return make_demo_data_source(options, task); });
}

// The data source and the policy as train builds them (build_experiment), so that what only the
// data decides is refused before any work: a dataset or image the task's options do not fit, an
// observation an equivariant encoder cannot type. Each file's shapes are read once per process
// for the same task and data sections (a sweep validates many jobs on a few files), and again
// when the file changes.
void check_policy_on_data(const Config& config, const Registry& registry,
                          const DemoDataOptions& data) {
  static std::mutex mutex;
  static std::map<std::string, PolicyShapes> shapes_of;
  std::error_code ec;
  const auto stamp = std::filesystem::last_write_time(data.path, ec).time_since_epoch().count();
  const ConfigNode* section = config.find("data");
  const std::string key =
      data.path + '\n' + std::to_string(stamp) + '\n' +
      (has_task(config) ? config_node_to_yaml(task_block(config)) : std::string("data-only")) +
      '\n' + (section ? config_node_to_yaml(*section) : std::string());
  PolicyShapes shapes;
  {
    std::lock_guard<std::mutex> lock(mutex);
    auto it = shapes_of.find(key);
    if (it == shapes_of.end()) {
      const TaskDeclaration task = task_declaration(config, registry, data);
      it = shapes_of.emplace(key, demo_data_source(config, data, task)->shapes()).first;
    }
    shapes = it->second;
  }
  (void)build_policy(config, registry, shapes, 0);
}

// The data section of an experiment that trains on demonstrations: of the simulated `task`, or
// of a data-only experiment (task null) declared by data.symmetry.
void validate_demonstrations(const Config& config, const Registry& registry,
                             const ValidationOptions& options, const Task* task) {
  const DemoDataOptions data = demo_options(config);
  if (task) {
    if (const ConfigNode* symmetry = config.find("data.symmetry")) {
      symmetry->fail("task '" + task->name() +
                     "' declares how its observations turn; data.symmetry is for data-only "
                     "experiments (no task: block)");
    }
  } else {
    data_only_declaration(config, data);
  }
  check_eval_schedule(config);
  if (options.require_data) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(data.path, ec)) {
      config.at("data.path")
          .fail("no dataset file '" + data.path + "'" +
                (std::filesystem::path(data.path).is_relative()
                     ? " (relative to " + std::filesystem::current_path(ec).string() + ")"
                     : "") +
                (task ? "; efflow collect writes one" : ""));
    }
    if (options.build_on_data) check_policy_on_data(config, registry, data);
  }
}

}  // namespace

bool is_data_only_experiment(const Config& config) { return !has_task(config); }

bool is_toy_experiment(const Config& config, const Registry& registry) {
  if (!has_task(config)) return false;
  const ConfigNode& block = task_block(config);
  return registry.has(ToyTask::kKind, block.at("type").as_string());
}

void validate_experiment(const Config& config, const Registry& registry,
                         const ValidationOptions& options) {
  experiment_schema().validate(config.root(), &registry);
  check_train_options(config);
  check_policy_options(config, registry);
  if (!has_task(config)) {
    validate_demonstrations(config, registry, options, nullptr);
    return;
  }
  const ConfigNode& block = task_block(config);
  if (is_toy_experiment(config, registry)) {
    if (const ConfigNode* every = config.find("train.diagnose_every");
        every && every->as_int() > 0) {
      every->fail(
          "the one-step diagnostics measure on held-out demonstrations (mask/valid); a "
          "toy task has none: set 0");
    }
    resolve_plugin(registry, ToyTask::kKind, block);  // unknown name or bad parameters fail here
    if (const ConfigNode* variant = block.find("variant")) {
      variant->fail("toy tasks have no variants");
    }
    if (const ConfigNode* data = config.find("data")) {
      data->fail("a toy task makes its own training set; remove the data section");
    }
  } else {
    const ConfigNode plugin = plugin_block(block);
    resolve_plugin(registry, Task::kKind, plugin);
    const std::shared_ptr<Task> task = create_plugin<Task>(registry, plugin);
    sim_variant(config, *task);
    validate_demonstrations(config, registry, options, task.get());
  }
}

Config resolved_experiment_config(const Config& config, const Registry& registry) {
  Config resolved = config;
  ConfigNode& root = resolved.mutable_root();
  experiment_schema().fill_defaults(root, registry, {"data"});
  if (!has_task(config)) return resolved;  // data-only
  ConfigNode& task = *root.mutable_find("task");
  const bool toy = is_toy_experiment(config, registry);
  // `variant` is efflow's key, not the task plugin's (plugin_block).
  fill_plugin_defaults(registry, toy ? ToyTask::kKind : Task::kKind, task, {"variant"});
  return resolved;
}

std::shared_ptr<Task> make_sim_task(const Config& config, const Registry& registry) {
  return create_plugin<Task>(registry, plugin_block(task_block(config)));
}

std::unique_ptr<Policy> build_policy(const Config& config, const Registry& registry,
                                     const PolicyShapes& shapes, uint64_t seed) {
  PolicyComponents components = policy_components(config, registry);
  Rng rng(seed);
  // build() of the encoder and the field sees the shapes: its errors belong to the policy block.
  return with_block_context(config.at("policy"), [&] {
    return std::make_unique<Policy>(std::move(components), shapes, rng);
  });
}

void fit_normalizers(Experiment& e) { fit_normalizers(e, e.data->normalizer_rows()); }

void fit_normalizers(Experiment& e, const TrainingRows& rows) {
  e.policy->fit_normalizers(rows.observations, rows.actions, e.data->action_plan(),
                            e.data->observation_plans());
}

std::unique_ptr<DataSource> build_held_out_data(const Config& config, const Registry& registry) {
  EFFLOW_CHECK(!is_toy_experiment(config, registry)) << "build_held_out_data: a toy task";
  DemoDataOptions options = demo_options(config);
  options.mask = "valid";
  options.demos = 0;
  options.rotation_augmentation = false;  // measured as the policy acts: unturned
  return demo_data_source(config, options, task_declaration(config, registry, options));
}

Experiment build_experiment(const Config& config, const Registry& registry, uint64_t seed) {
  Experiment e;
  e.objective_name = config.at("policy").at("objective").at("type").as_string();
  if (is_toy_experiment(config, registry)) {
    e.toy_task = create_plugin<ToyTask>(registry, task_block(config));
    e.task_name = e.toy_task->name();
    Rng data_rng = Rng(seed + 1).fork();
    e.data = make_toy_data_source(*e.toy_task, data_rng);
  } else {
    const DemoDataOptions options = demo_options(config);
    e.action_steps = options.action_steps;
    if (has_task(config)) {
      const std::shared_ptr<Task> task = make_sim_task(config, registry);
      e.task_name = task->name();
      e.variant = sim_variant(config, *task);
      e.data = demo_data_source(config, options, declaration_of(*task));
    } else {
      e.data_only = true;
      e.task_name = "data-only";
      e.data = demo_data_source(config, options, data_only_declaration(config, options));
      if (!e.data->has_held_out_demos()) {
        config.at("data.path")
            .fail("'" + options.path +
                  "' has no held-out demos (mask/valid): a data-only experiment is evaluated on "
                  "them (validation loss, action errors)");
      }
    }
  }
  e.policy = build_policy(config, registry, e.data->shapes(), seed);
  const ConfigNode* sampler = config.at("policy").find("sampler");
  e.sampler_name =
      sampler ? sampler->at("type").as_string() : e.policy->objective().default_sampler();
  return e;
}

}  // namespace efflow
