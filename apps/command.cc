#include "command.h"

#include <signal.h>

#include <algorithm>
#include <charconv>
#include <cstdint>
#include <filesystem>
#include <string>

#include "efflow/base/error.h"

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

namespace {

// "in [1, 10000]", or ">= 0" when only the lower bound matters.
std::string range_words(int64_t min, int64_t max) {
  if (max == INT64_MAX) return ">= " + std::to_string(min);
  return "in [" + std::to_string(min) + ", " + std::to_string(max) + "]";
}
std::string expected_integer(int64_t min, int64_t max) {
  return "expected an integer " + range_words(min, max);
}

// "" when `text` is a decimal integer in [min, max] (stored in *value), else what was expected
// and what was given.
std::string integer_problem(const std::string& text, int64_t min, int64_t max,
                            int64_t* parsed = nullptr) {
  int64_t value = 0;
  const char* begin = text.data() + (text.rfind('+', 0) == 0 ? 1 : 0);
  const char* end = text.data() + text.size();
  auto [stop, error] = std::from_chars(begin, end, value);
  if (text.empty() || error != std::errc() || stop != end || value < min || value > max) {
    return expected_integer(min, max) + ", got '" + text + "'";
  }
  if (parsed) *parsed = value;
  return "";
}

// The description follows the type in --help: "--episodes INT:[1, 100000]".
std::string range_brackets(int64_t min, int64_t max) {
  if (max == INT64_MAX) return ">= " + std::to_string(min);
  return "[" + std::to_string(min) + ", " + std::to_string(max) + "]";
}

// Checks the text and rewrites it in canonical decimal, because CLI11's own conversion reads a
// leading 0 as octal: `--index 010` (as `sweep status` prints job 10) would otherwise be job 8.
CLI::Validator integer_in(int64_t min, int64_t max) {
  return CLI::Validator(
      [min, max](std::string& text) {
        int64_t value = 0;
        std::string problem = integer_problem(text, min, max, &value);
        if (problem.empty()) text = std::to_string(value);
        return problem;
      },
      range_brackets(min, max), "");
}

template <class T>
CLI::Option* add_integer(CLI::App* cmd, const std::string& name, T& value, const std::string& doc,
                         int64_t min, int64_t max) {
  return cmd->add_option(name, value, doc)->transform(integer_in(min, max));
}

}  // namespace

int64_t parse_int_option(const std::string& option, const std::string& text, int64_t min,
                         int64_t max) {
  if (std::string problem = integer_problem(text, min, max); !problem.empty()) {
    throw CLI::ValidationError(option, problem);
  }
  return std::stoll(text);
}

CLI::Option* add_int_option(CLI::App* cmd, const std::string& name, int& value,
                            const std::string& doc, int64_t min, int64_t max) {
  return add_integer(cmd, name, value, doc, std::max<int64_t>(min, INT32_MIN),
                     std::min<int64_t>(max, INT32_MAX));
}

CLI::Option* add_int_option(CLI::App* cmd, const std::string& name, int64_t& value,
                            const std::string& doc, int64_t min, int64_t max) {
  return add_integer(cmd, name, value, doc, min, max);
}

CLI::Option* add_int_list_option(CLI::App* cmd, const std::string& name, std::vector<int>& values,
                                 const std::string& doc, int64_t min, int64_t max) {
  min = std::max<int64_t>(min, INT32_MIN);
  max = std::min<int64_t>(max, INT32_MAX);
  // The raw strings, split here: CLI11's delimiter splitting silently drops empty elements.
  auto* option = cmd->add_option_function<std::vector<std::string>>(
      name,
      [&values, name, min, max](const std::vector<std::string>& given) {
        values.clear();
        for (const std::string& text : given) {
          size_t start = 0;
          while (true) {
            const size_t comma = text.find(',', start);
            const std::string part = text.substr(start, comma - start);
            if (part.empty()) {
              throw CLI::ValidationError(name, "expected comma-separated integers " +
                                                   range_words(min, max) + " (e.g. 1,2,5), got '" +
                                                   text + "' (an empty element)");
            }
            values.push_back(static_cast<int>(parse_int_option(name, part, min, max)));
            if (comma == std::string::npos) break;
            start = comma + 1;
          }
        }
      },
      doc);
  return option->type_name("INT,...:" + range_brackets(min, max));
}

const std::atomic<bool>* catch_stop_signals() {
  struct sigaction action = {};
  action.sa_handler = on_stop_signal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
  return &g_stop;
}

void check_output_file(const std::string& option, const std::string& path,
                       const std::string& extension) {
  namespace fs = std::filesystem;
  const fs::path file(path);
  if (file.has_parent_path() && !fs::is_directory(file.parent_path()))
    throw UserError(option + " '" + path + "': folder '" + file.parent_path().string() +
                    "' does not exist");
  const std::string wanted =
      extension.empty() ? "a file name" : "a file name ending in " + extension;
  if (fs::is_directory(file))
    throw UserError(option + " '" + path + "' is a folder; expected " + wanted);
  if (!extension.empty() && file.extension() != extension)
    throw UserError(option + " '" + path + "': expected " + wanted);
}

}  // namespace efflow::app
