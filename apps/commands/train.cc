// `efflow train CONFIG [key=value ...] [--out DIR] [--resume RUN_DIR]`: resolves and validates
// the config, trains, and prints the run directory (last line of stdout, so scripts can capture
// it). `efflow train --resume RUN_DIR` alone continues a run from its own config.yaml. Ctrl-C or
// SIGTERM stops it at the next step with checkpoints/latest.h5 written (exit code 130).
#include <cstdio>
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
  std::string resume;
};

void run_train(const TrainArgs& args) {
  if (args.config.empty() && args.resume.empty()) {
    throw UserError("train: give an experiment config, or --resume RUN_DIR");
  }
  if (!args.resume.empty() && !args.out.empty()) {
    throw UserError("train: --resume RUN_DIR continues that run; --out does not apply");
  }
  const std::string config_path = args.config.empty() ? run_config_path(args.resume) : args.config;
  const Config config = Config::load(config_path, args.overrides);
  const Registry& registry = Registry::global();
  // The experiment is built first thing in train_experiment: what the data decides is refused
  // there, before a step is taken.
  validate_experiment(config, registry, {.require_data = true, .build_on_data = false});
  TrainOptions options;
  options.resume = !args.resume.empty();
  options.stop = catch_stop_signals();
  const std::string run_dir = options.resume ? args.resume : args.out;  // empty: the default
  const TrainOutcome outcome = train_experiment(config, registry, run_dir, options);
  if (outcome.interrupted) {
    std::fprintf(stderr, "train: stopped at step %lld; continue with: efflow train --resume %s\n",
                 static_cast<long long>(outcome.steps), outcome.run_dir.c_str());
    set_exit_code(130);
    return;
  }
  std::cout << outcome.run_dir << std::endl;
}

void setup_train(CLI::App& parent) {
  auto args = std::make_shared<TrainArgs>();
  CLI::App* cmd = parent.add_subcommand("train", "Train a policy from an experiment config");
  cmd->add_option("config", args->config, "Experiment config (YAML)");
  cmd->add_option("overrides", args->overrides, "Overrides a.b.c=value (YAML-typed)");
  cmd->add_option("--out", args->out, "Run directory (default runs/<name>/<timestamp>)");
  cmd->add_option(
      "--resume", args->resume,
      "Continue this run from its latest checkpoint (bit-identical to no interruption)");
  cmd->callback([args] { run_train(*args); });
}

}  // namespace
EFFLOW_COMMAND(setup_train);
}  // namespace efflow::app
