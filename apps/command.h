// Subcommands of the `efflow` binary. Each lives in apps/commands/<name>.cc and registers
// itself with EFFLOW_COMMAND(setup_fn), where setup_fn adds a CLI11 subcommand and its
// callback to the parent app. Callbacks throw efflow::UserError for bad input; main() turns
// that into one line on stderr and exit code 2. A callback may also set the exit code
// explicitly with set_exit_code (e.g. `efflow replay` returns 1 when a demo fails).
#pragma once

#include <CLI/CLI.hpp>
#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

namespace efflow::app {

// Upper bounds of the count options, shared so that every command accepts the same values:
// generous for any real run, small enough that the work they size (and its memory) can be done.
inline constexpr int64_t kMaxNfe = 10000;
inline constexpr int64_t kMaxEpisodes = 100000;
inline constexpr int64_t kMaxSamples = 1000000;  // toy evaluation samples per NFE
inline constexpr int64_t kMaxProjections = 100000;
inline constexpr int64_t kMaxWorkers = 1024;  // threads or processes
inline constexpr int64_t kMaxSeed = INT64_MAX;
inline constexpr int64_t kMaxImageSize = 4096;  // pixels per side of a rendered camera view
inline constexpr int64_t kMaxSteps = 1000000;   // simulation steps

// Integer options, all parsed here so that each gets the same checks: a plain decimal integer
// (no "1e11", no "0x10") in [min, max], else one line "--episodes: expected an integer in
// [1, 100000], got '0'" and exit code 2. CLI11 would accept what its own conversion takes.
CLI::Option* add_int_option(CLI::App* cmd, const std::string& name, int& value,
                            const std::string& doc, int64_t min, int64_t max);
CLI::Option* add_int_option(CLI::App* cmd, const std::string& name, int64_t& value,
                            const std::string& doc, int64_t min, int64_t max);
// A comma-separated list ("--nfe 1,2,5", or the option repeated): every element as above and
// none empty ("1," and "1,,2" are refused; CLI11's own splitting drops empty elements).
CLI::Option* add_int_list_option(CLI::App* cmd, const std::string& name, std::vector<int>& values,
                                 const std::string& doc, int64_t min, int64_t max);
// The value of `text` if it is a decimal integer in [min, max]; otherwise throws
// CLI::ValidationError naming `option` (main() prints it as one line, exit code 2).
int64_t parse_int_option(const std::string& option, const std::string& text, int64_t min,
                         int64_t max);

// Checks an output file option before any work starts (OpenCV and HDF5 find a missing folder
// only when they write, after minutes of work and in messages of their own): its folder must
// exist, it must not be a folder, and it must end in `extension` (".png"; "" = any).
void check_output_file(const std::string& option, const std::string& path,
                       const std::string& extension);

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
