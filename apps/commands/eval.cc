// `efflow eval RUN_DIR [--nfe 1,2,5,10]`: measures a trained toy run and writes RUN_DIR/eval.json.
#include <iostream>

#include "command.h"
#include "efflow/train/evaluate.h"

namespace efflow::app {
namespace {

struct EvalArgs {
  std::string run_dir;
  std::vector<int> nfe = {1, 2, 5, 10};
  int64_t samples = 4000;
  int projections = 128;
  bool raw_weights = false;
};

void run_eval(const EvalArgs& args) {
  ToyEvalOptions options;
  options.nfe = args.nfe;
  options.samples = args.samples;
  options.projections = args.projections;
  options.use_ema = !args.raw_weights;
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
