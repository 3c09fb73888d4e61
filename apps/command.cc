#include "command.h"

namespace efflow::app {
namespace {
std::vector<CommandSetup>& setups() {
  static std::vector<CommandSetup> all;
  return all;
}
int g_exit_code = 0;
}  // namespace

CommandRegistrar::CommandRegistrar(CommandSetup setup) { setups().push_back(setup); }
const std::vector<CommandSetup>& command_setups() { return setups(); }
void set_exit_code(int code) { g_exit_code = code; }
int exit_code() { return g_exit_code; }

}  // namespace efflow::app
