// `efflow train CONFIG [key=value ...] [--out DIR]`: resolves and validates the config, trains,
// and prints the run directory (last line of stdout, so scripts can capture it).
#include <iostream>

#include "command.h"
#include "efflow/config/config.h"
#include "efflow/train/experiment.h"
#include "efflow/train/trainer.h"

namespace efflow::app {
namespace {

struct TrainArgs {
  std::string config;
  std::vector<std::string> overrides;
  std::string out;
};

void run_train(const TrainArgs& args) {
  const Config config = Config::load(args.config, args.overrides);
  const Registry& registry = Registry::global();
  validate_experiment(config, registry);
  const std::string run_dir = args.out.empty() ? default_run_dir(config) : args.out;
  const TrainOutcome outcome = train_experiment(config, registry, run_dir);
  std::cout << outcome.run_dir << std::endl;
}

void setup_train(CLI::App& parent) {
  auto args = std::make_shared<TrainArgs>();
  CLI::App* cmd = parent.add_subcommand("train", "Train a policy from an experiment config");
  cmd->add_option("config", args->config, "Experiment config (YAML)")->required();
  cmd->add_option("overrides", args->overrides, "Overrides a.b.c=value (YAML-typed)");
  cmd->add_option("--out", args->out, "Run directory (default runs/<name>/<timestamp>)");
  cmd->callback([args] { run_train(*args); });
}

}  // namespace
EFFLOW_COMMAND(setup_train);
}  // namespace efflow::app
