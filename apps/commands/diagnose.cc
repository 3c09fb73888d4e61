// `efflow diagnose RUN_DIR [--checkpoint best|final|latest] [--nfe 1,3]`: the one-step
// diagnostics of a simulated run's checkpoint on the held-out demonstrations of its data file
// (mask/valid), without rollouts: the error of the one-step estimate per t, split into bias and
// noise variance, and the error, spread and gripper error of the samples at each NFE
// (core/train/diagnostics.h). Prints JSON on stdout and writes nothing, so archived runs can be
// measured as they are. Training logs the same measurement with train.diagnose_every.
#include <iostream>

#include "command.h"
#include "efflow/train/evaluate.h"

namespace efflow::app {
namespace {

struct DiagnoseArgs {
  std::string run_dir;
  std::string checkpoint = "final";
  std::vector<int> nfe;
};

void setup_diagnose(CLI::App& parent) {
  auto args = std::make_shared<DiagnoseArgs>();
  CLI::App* cmd = parent.add_subcommand(
      "diagnose", "One-step diagnostics of a simulated run on its held-out demonstrations");
  cmd->add_option("run_dir", args->run_dir, "Run directory printed by efflow train")->required();
  cmd->add_option("--checkpoint", args->checkpoint, "best, final or latest");
  add_int_list_option(cmd, "--nfe", args->nfe,
                      "Numbers of function evaluations (default: the "
                      "run's eval.nfe)",
                      1, kMaxNfe);
  cmd->callback([args] {
    std::cout << diagnose_sim_run(args->run_dir, Registry::global(), args->checkpoint, args->nfe)
              << std::endl;
  });
}

}  // namespace
EFFLOW_COMMAND(setup_diagnose);
}  // namespace efflow::app
