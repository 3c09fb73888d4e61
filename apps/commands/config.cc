// `efflow config FILE [KEY=VALUE...]`: prints the resolved config (defaults composed,
// overrides applied) as YAML that loads again on its own, the same text every run directory
// keeps as config.yaml. --check also validates it against the experiment schema and plugins.
#include "efflow/config/config.h"

#include <iostream>
#include <memory>

#include "command.h"
#include "efflow/config/schema.h"
#include "efflow/registry/registry.h"

namespace efflow::app {
namespace {

struct ConfigOptions {
  std::string file;
  std::vector<std::string> overrides;
  bool check = false;
};

void run_config(const ConfigOptions& options) {
  Config config = Config::load(options.file, options.overrides);
  if (options.check) {
    if (experiment_schema().empty()) {
      throw UserError("--check: no config sections are registered in this build of efflow");
    }
    experiment_schema().validate(config.root(), &Registry::global());
  }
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
                    "Also validate every section and plugin block (unknown keys, types, names)");
  command->callback([options] { run_config(*options); });
}

}  // namespace

EFFLOW_COMMAND(setup_config);

}  // namespace efflow::app
