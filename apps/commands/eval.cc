// `efflow eval RUN_DIR [--nfe 1,2,5,10]`: measures a trained toy run and writes RUN_DIR/eval.json.
#include <iostream>

#include "command.h"
#include "efflow/train/evaluate.h"

namespace efflow::app {
namespace {

// Flags left unset keep the run's eval: section (config.yaml).
struct EvalArgs {
  std::string run_dir;
  std::vector<int> nfe;
  int64_t samples = 0;
  int projections = 0;
  bool raw_weights = false;
};

void run_eval(const EvalArgs& args) {
  ToyEvalOptions options = toy_eval_options(args.run_dir);
  if (!args.nfe.empty()) options.nfe = args.nfe;
  if (args.samples > 0) options.samples = args.samples;
  if (args.projections > 0) options.projections = args.projections;
  if (args.raw_weights) options.use_ema = false;
  for (int n : options.nfe) {
    if (n < 1) throw UserError("--nfe: expected positive integers, got " + std::to_string(n));
  }
  const ToyEvalResult result = evaluate_toy_run(args.run_dir, Registry::global(), options);
  std::cout << toy_eval_json(result) << std::endl;
}

void setup_eval(CLI::App& parent) {
  auto args = std::make_shared<EvalArgs>();
  CLI::App* cmd = parent.add_subcommand("eval", "Evaluate a trained run; writes RUN_DIR/eval.json");
  cmd->add_option("run_dir", args->run_dir, "Run directory printed by efflow train")->required();
  cmd->add_option("--nfe", args->nfe, "Numbers of function evaluations")->delimiter(',');
  cmd->add_option("--samples", args->samples, "Samples per NFE (>= 4000 for the report)");
  cmd->add_option("--projections", args->projections, "Sliced Wasserstein directions");
  cmd->add_flag("--raw-weights", args->raw_weights, "Use the trained weights, not the EMA");
  cmd->callback([args] { run_eval(*args); });
}

}  // namespace
EFFLOW_COMMAND(setup_eval);
}  // namespace efflow::app
