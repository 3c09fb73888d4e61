// `efflow export RUN_DIR [--checkpoint best|final|latest] --out FILE [--recording REC]`: the
// run's policy as one self-describing file (core/runtime/bundle.h) that the runtime's C API and
// its Python binding act from, with no dataset and no config files; with --recording also the
// inputs of a few dozen control steps of it acting in the run's task and the actions it took,
// which runtime/examples/act_from_recording.{c,py} must reproduce. Written atomically: a failed
// export leaves no file.
#include <filesystem>
#include <iostream>

#include "command.h"
#include "efflow/base/atomic_file.h"
#include "efflow/train/evaluate.h"

namespace efflow::app {
namespace {

struct ExportArgs {
  std::string run_dir;
  std::string checkpoint = "final";
  std::string out;
  std::string recording;
  int recording_steps = 40;
};

void setup_export(CLI::App& parent) {
  auto args = std::make_shared<ExportArgs>();
  CLI::App* cmd = parent.add_subcommand(
      "export", "Write a simulated run's policy as one bundle file for the runtime");
  cmd->add_option("run_dir", args->run_dir, "Run directory printed by efflow train")->required();
  cmd->add_option("--checkpoint", args->checkpoint, "best, final or latest");
  cmd->add_option("--out", args->out, "Bundle file to write (e.g. policy.efpb)")->required();
  cmd->add_option("--recording", args->recording,
                  "Also write FILE: the inputs of the bundle acting in the run's task, one line "
                  "per step, and FILE.actions: the actions it took (to check an integration)");
  cmd->add_option("--recording-steps", args->recording_steps, "Control steps to record");
  cmd->callback([args] {
    std::error_code ec;
    if (std::filesystem::is_directory(args->out, ec)) {
      throw UserError("--out: " + args->out + " is a directory; expected a file name");
    }
    const PolicyBundle bundle = export_sim_run(args->run_dir, Registry::global(), args->checkpoint);
    const std::string bytes = serialize_policy_bundle(bundle);
    RuntimeRecording recording;
    if (!args->recording.empty()) {
      recording =
          record_runtime_episode(args->run_dir, Registry::global(), bundle, args->recording_steps);
    }
    write_file_atomically(args->out, bytes);
    if (!args->recording.empty()) {
      write_file_atomically(args->recording, recording.observations);
      write_file_atomically(args->recording + ".actions", recording.actions);
    }
    std::cout << "wrote " << args->out << " (" << bytes.size() << " bytes, "
              << bundle.tensors.size() << " tensors, " << bundle.decision.features.size()
              << " observations, NFE " << bundle.decision.selection.nfe << ", from "
              << bundle.source << ")" << std::endl;
  });
}

}  // namespace
EFFLOW_COMMAND(setup_export);
}  // namespace efflow::app
