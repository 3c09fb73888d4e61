// `efflow export RUN_DIR [--checkpoint best|final|latest] --out FILE`: the run's policy as one
// self-describing file (core/runtime/bundle.h) that the runtime's C API, its C++ wrapper and
// its Python binding act from, with no dataset and no config files. Written atomically: a
// failed export leaves no file.
#include <filesystem>
#include <iostream>

#include "command.h"
#include "efflow/train/atomic_file.h"
#include "efflow/train/evaluate.h"

namespace efflow::app {
namespace {

struct ExportArgs {
  std::string run_dir;
  std::string checkpoint = "final";
  std::string out;
};

void setup_export(CLI::App& parent) {
  auto args = std::make_shared<ExportArgs>();
  CLI::App* cmd = parent.add_subcommand(
      "export", "Write a simulated run's policy as one bundle file for the runtime");
  cmd->add_option("run_dir", args->run_dir, "Run directory printed by efflow train")->required();
  cmd->add_option("--checkpoint", args->checkpoint, "best, final or latest");
  cmd->add_option("--out", args->out, "Bundle file to write (e.g. policy.efpb)")->required();
  cmd->callback([args] {
    std::error_code ec;
    if (std::filesystem::is_directory(args->out, ec)) {
      throw UserError("--out: " + args->out + " is a directory; expected a file name");
    }
    const PolicyBundle bundle = export_sim_run(args->run_dir, Registry::global(), args->checkpoint);
    const std::string bytes = serialize_policy_bundle(bundle);
    write_file_atomically(args->out, bytes);
    std::cout << "wrote " << args->out << " (" << bytes.size() << " bytes, "
              << bundle.tensors.size() << " tensors, " << bundle.decision.features.size()
              << " observations, NFE " << bundle.decision.selection.nfe << ", from "
              << bundle.source << ")" << std::endl;
  });
}

}  // namespace
EFFLOW_COMMAND(setup_export);
}  // namespace efflow::app
