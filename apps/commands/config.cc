// `efflow config FILE [KEY=VALUE...]`: prints the resolved config (defaults composed,
// overrides applied) as YAML that loads again on its own; with --defaults also every default of
// its sections and plugin blocks, the text a run directory keeps as config.yaml. It is
// validated first, by the checks `efflow train` runs before it starts (validate_experiment:
// every section, plugin block, task, policy option and the evaluation schedule), so a typo'd
// key is exit 2 here too; --no-check prints a fragment (a policy file, base/train) that is not
// a whole experiment.
#include "efflow/config/config.h"

#include <iostream>
#include <memory>

#include "command.h"
#include "efflow/registry/registry.h"
#include "efflow/registry/schema.h"
#include "efflow/train/experiment.h"

namespace efflow::app {
namespace {

struct ConfigOptions {
  std::string file;
  std::vector<std::string> overrides;
  bool check = false;  // accepted for older scripts: checking is the default
  bool no_check = false;
  bool defaults = false;
};

void run_config(const ConfigOptions& options) {
  Config config = Config::load(options.file, options.overrides);
  if (options.check && options.no_check) throw UserError("--check and --no-check: give one");
  if (!options.no_check) {
    if (experiment_schema().empty()) {
      throw UserError("config: no config sections are registered in this build of efflow");
    }
    validate_experiment(config, Registry::global());
  } else if (options.defaults) {
    throw UserError(
        "--defaults: the plugins' defaults are known only for a whole, valid "
        "experiment; leave out --no-check");
  }
  if (options.defaults) config = resolved_experiment_config(config, Registry::global());
  std::vector<std::string> header = {"efflow resolved config of " + options.file};
  for (const std::string& o : options.overrides) header.push_back("override: " + o);
  std::cout << config.to_yaml(header);
}

void setup_config(CLI::App& parent) {
  auto options = std::make_shared<ConfigOptions>();
  CLI::App* command = parent.add_subcommand(
      "config", "Print the resolved config (defaults composed, overrides applied)");
  command->add_option("file", options->file, "Config file (YAML)")->required();
  command->add_option("overrides", options->overrides,
                      "KEY=VALUE overrides, VALUE in YAML (train.steps=2000, "
                      "eval.nfe=[1,3,5] task=stack_d1)");
  command->add_flag("--check", options->check,
                    "Validate it as train would (the default; kept for older scripts)");
  command->add_flag("--defaults", options->defaults,
                    "Also write out every default (each plugin's too), as a run's config.yaml");
  command->add_flag("--no-check", options->no_check,
                    "Print without validating (a fragment such as a policy file)");
  command->callback([options] { run_config(*options); });
}

}  // namespace

EFFLOW_COMMAND(setup_config);

}  // namespace efflow::app
