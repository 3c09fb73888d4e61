#include "efflow/train/experiment.h"

#include "efflow/config/schema.h"

namespace efflow {
namespace {

ConfigSchema policy_schema() {
  ConfigSchema s("the policy: one plugin per role");
  s.plugin("encoder", "encoder", true, "observation history -> condition");
  s.plugin("velocity_field", "velocity_field", true, "the network u(x, t, condition)");
  s.plugin("objective", "objective", true, "training loss");
  s.plugin("sampler", "sampler", false, "inference; default: the objective's");
  return s;
}

ConfigSchema top_schema() {
  ConfigSchema s;
  s.field({"name", ParamType::kString, std::string("run"), "run name: runs/<name>/<timestamp>"});
  // The task block names a plugin of kind toy_task or task: checked by validate_experiment.
  s.free_form("task", "{type: <toy_task or task plugin>, ...parameters}");
  s.section("policy", policy_schema());
  return s;
}

EFFLOW_CONFIG_SECTION("", top_schema);

const ConfigNode& task_block(const Config& config) {
  const ConfigNode& block = config.at("task");
  if (!block.is_map()) block.fail("expected a map {type: <task>, ...}");
  return block;
}

}  // namespace

bool is_toy_experiment(const Config& config, const Registry& registry) {
  const ConfigNode& block = task_block(config);
  return registry.has(ToyTask::kKind, block.at("type").as_string());
}

void validate_experiment(const Config& config, const Registry& registry) {
  experiment_schema().validate(config.root(), &registry);
  const ConfigNode& block = task_block(config);
  const std::string kind = is_toy_experiment(config, registry) ? ToyTask::kKind : "task";
  resolve_plugin(registry, kind, block);  // unknown name or bad parameters fail here
}

ToyExperiment build_toy_experiment(const Config& config, const Registry& registry, uint64_t seed) {
  if (!is_toy_experiment(config, registry)) {
    task_block(config).at("type").fail(
        "training on simulated tasks needs a demonstration dataset, which efflow train does not "
        "read yet; use a toy task (efflow plugins lists kind toy_task)");
  }
  ToyExperiment e;
  e.task = create_plugin<ToyTask>(registry, task_block(config));
  e.task_name = e.task->name();
  const ConfigNode& policy = config.at("policy");
  PolicyComponents c;
  c.encoder = create_plugin<Encoder>(registry, policy.at("encoder"));
  c.field = create_plugin<VelocityField>(registry, policy.at("velocity_field"));
  c.objective = create_plugin<Objective>(registry, policy.at("objective"));
  e.objective_name = policy.at("objective").at("type").as_string();
  if (const ConfigNode* sampler = policy.find("sampler")) {
    c.sampler = create_plugin<Sampler>(registry, *sampler);
  } else {
    ConfigNode block = ConfigNode::map();
    block.set("type", ConfigNode::from_string(c.objective->default_sampler()));
    c.sampler = create_plugin<Sampler>(registry, block);
  }
  Rng rng(seed);
  e.policy = std::make_unique<Policy>(std::move(c), e.task->shapes(), rng);
  return e;
}

}  // namespace efflow
