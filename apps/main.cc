// The `efflow` command line: one binary, subcommands registered from apps/commands/.
#include <cstdlib>
#include <iostream>

#include "command.h"
#include "efflow/tensor/error.h"
#include "efflow/tensor/threads.h"

int main(int argc, char** argv) {
  CLI::App app{"efflow: fast equivariant flow-matching policies for robot manipulation"};
  app.require_subcommand(1);
  int threads = 0;
  app.add_option("--threads", threads,
                 "Threads for GEMM and engine loops (0: EFFLOW_NUM_THREADS or all cores)");
  app.parse_complete_callback([&] {
    if (threads > 0) efflow::set_num_threads(threads);
  });
  for (auto setup : efflow::app::command_setups()) setup(app);
  try {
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
  } catch (const std::exception& e) {
    std::cerr << "efflow: internal error: " << e.what() << "\n";
    return 1;
  }
  return efflow::app::exit_code();
}
