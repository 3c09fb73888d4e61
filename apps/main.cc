// The `efflow` command line: one binary, subcommands registered from apps/commands/.
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <new>
#include <string>
#include <vector>

#include "command.h"
#include "efflow/base/error.h"
#include "efflow/base/version.h"
#include "efflow/registry/registry.h"
#include "efflow/tensor/threads.h"

namespace {

// CLI11 answers a mistyped subcommand with "A subcommand is required", which hides the typo:
// the first word that is not an option of the app (nor an option's value) must be one of the
// subcommands, else the message names it and lists them.
void check_subcommand_name(const CLI::App& app, int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--") return;
    if (arg.rfind('-', 0) == 0) {
      const CLI::Option* option = app.get_option_no_throw(arg.substr(0, arg.find('=')));
      if (option != nullptr && option->get_type_size() > 0 && arg.find('=') == std::string::npos) {
        ++i;  // the option's value
      }
      continue;
    }
    std::vector<std::string> names;
    for (const CLI::App* sub : app.get_subcommands({})) {
      if (sub->check_name(arg)) return;
      names.push_back(sub->get_name());
    }
    std::string message = "unknown subcommand '" + arg + "'";
    if (std::string near = efflow::nearest_name(arg, names); !near.empty()) {
      message += " (did you mean " + near + "?)";
    }
    message += "; expected one of:";
    for (size_t k = 0; k < names.size(); ++k) message += (k ? ", " : " ") + names[k];
    throw efflow::UserError(message);
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"efflow: fast equivariant flow-matching policies for robot manipulation"};
  app.require_subcommand(1);
  // `efflow --version`: the release and the commit it was built from (run.json records both).
  app.set_version_flag("--version", "efflow " + efflow::efflow_version() + " (commit " +
                                        efflow::efflow_git_commit() + ")");
  int threads = 0;
  efflow::app::add_int_option(
      &app, "--threads", threads,
      "Threads for GEMM and engine loops (0: EFFLOW_NUM_THREADS or all cores)", 0,
      efflow::app::kMaxWorkers);
  app.parse_complete_callback([&] {
    if (threads > 0) efflow::set_num_threads(threads);
  });
  for (auto setup : efflow::app::command_setups()) setup(app);
  try {
    check_subcommand_name(app, argc, argv);
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);
    // One line, like every other bad-input message.
    std::cerr << "efflow: error: " << e.what() << " (see efflow --help)\n";
    return 2;
  } catch (const efflow::UserError& e) {
    std::cerr << "efflow: error: " << e.what() << "\n";
    return 2;
  } catch (const std::bad_alloc&) {
    // Memory runs out when something the user sized is too big for the machine far more often
    // than through a bug, so it is reported as bad input; validation should have caught it.
    std::cerr << "efflow: error: out of memory: a size in the config or on the command line "
                 "(batch_size, hidden_dims, --samples, ...) is too large for this machine\n";
    return 2;
  } catch (const std::filesystem::filesystem_error& e) {
    // A folder or file the machine refuses (read-only, permissions, a name too long, ...): the
    // user's to fix, so one line naming the path and why, as for other bad input.
    std::cerr << "efflow: error: '" << e.path1().string() << "'";
    if (!e.path2().empty()) std::cerr << " -> '" << e.path2().string() << "'";
    std::cerr << ": " << e.code().message() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "efflow: internal error: " << e.what() << "\n";
    return 1;
  }
  return efflow::app::exit_code();
}
