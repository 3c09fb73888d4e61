#include "command.h"

#include <signal.h>

namespace efflow::app {
namespace {
std::vector<CommandSetup>& setups() {
  static std::vector<CommandSetup> all;
  return all;
}
int g_exit_code = 0;
std::atomic<bool> g_stop{false};
void on_stop_signal(int) { g_stop = true; }
}  // namespace

CommandRegistrar::CommandRegistrar(CommandSetup setup) { setups().push_back(setup); }
const std::vector<CommandSetup>& command_setups() { return setups(); }
void set_exit_code(int code) { g_exit_code = code; }
int exit_code() { return g_exit_code; }

const std::atomic<bool>* catch_stop_signals() {
  struct sigaction action = {};
  action.sa_handler = on_stop_signal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
  return &g_stop;
}

}  // namespace efflow::app
