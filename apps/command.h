// Subcommands of the `efflow` binary. Each lives in apps/commands/<name>.cc and registers
// itself with EFFLOW_COMMAND(setup_fn), where setup_fn adds a CLI11 subcommand and its
// callback to the parent app. Callbacks throw efflow::UserError for bad input; main() turns
// that into one line on stderr and exit code 2. A callback may also set the exit code
// explicitly with set_exit_code (e.g. `efflow replay` returns 1 when a demo fails).
#pragma once

#include <CLI/CLI.hpp>
#include <atomic>

namespace efflow::app {

using CommandSetup = void (*)(CLI::App& parent);

struct CommandRegistrar {
  explicit CommandRegistrar(CommandSetup setup);
};
const std::vector<CommandSetup>& command_setups();

void set_exit_code(int code);
int exit_code();

// From now on SIGINT (Ctrl-C) and SIGTERM (kill; Slurm before a time limit) set the returned
// flag instead of killing the process: long work checks it, checkpoints and returns. No
// SA_RESTART, so that a blocking waitpid wakes up to look at it.
const std::atomic<bool>* catch_stop_signals();

}  // namespace efflow::app

#define EFFLOW_COMMAND(setup_fn) \
  static ::efflow::app::CommandRegistrar efflow_command_registrar_##setup_fn(setup_fn)
