// `efflow plugins`: what the registry found (kind, name, version, library), and
// `efflow plugins describe NAME|KIND/NAME`: a plugin's parameters with type, default, accepted
// values and doc.
#include <algorithm>
#include <iomanip>
#include <iostream>
#include <memory>

#include "command.h"
#include "efflow/registry/registry.h"

namespace efflow::app {
namespace {

struct PluginsOptions {
  std::string kind;
  std::string name;
};

void print_table(const std::vector<std::vector<std::string>>& rows) {
  std::vector<size_t> widths;
  for (const auto& row : rows) {
    widths.resize(std::max(widths.size(), row.size()));
    for (size_t i = 0; i < row.size(); ++i) widths[i] = std::max(widths[i], row[i].size());
  }
  for (const auto& row : rows) {
    std::string line;
    for (size_t i = 0; i < row.size(); ++i) {
      line += row[i];
      if (i + 1 < row.size()) line += std::string(widths[i] - row[i].size() + 2, ' ');
    }
    std::cout << line << "\n";
  }
}

void list_plugins(const PluginsOptions& options) {
  const Registry& registry = Registry::global();
  // An unknown kind would print "no nope plugins found", which reads like a search-path
  // problem; it is a typo, so say so.
  const std::vector<std::string> kinds = Registry::known_kinds();
  if (!options.kind.empty() && std::find(kinds.begin(), kinds.end(), options.kind) == kinds.end()) {
    std::string message = "--kind: unknown plugin kind '" + options.kind + "'";
    if (std::string near = nearest_name(options.kind, kinds); !near.empty()) {
      message += " (did you mean " + near + "?)";
    }
    message += "; known kinds:";
    for (size_t i = 0; i < kinds.size(); ++i) message += (i ? ", " : " ") + kinds[i];
    throw UserError(message);
  }
  std::vector<std::vector<std::string>> rows = {{"KIND", "NAME", "VERSION", "LIBRARY"}};
  for (const PluginComponent& c : registry.components()) {
    if (!options.kind.empty() && c.kind != options.kind) continue;
    rows.push_back({c.kind, c.name, c.library_version, c.library_path});
  }
  if (rows.size() == 1) {
    std::string where;
    for (const std::string& dir : Registry::search_path()) where += " " + dir;
    std::cout << "no " << (options.kind.empty() ? "" : options.kind + " ")
              << "plugins found (searched:" << where << "; add folders to EFFLOW_PLUGIN_PATH)\n";
    return;
  }
  print_table(rows);
}

void describe_plugin(const PluginsOptions& options) {
  const Registry& registry = Registry::global();
  std::string kind;
  std::string name = options.name;
  if (size_t slash = name.find('/'); slash != std::string::npos) {
    kind = name.substr(0, slash);
    name = name.substr(slash + 1);
  }
  std::vector<PluginComponent> matches;
  std::vector<std::string> all_ids;
  for (const PluginComponent& c : registry.components()) {
    all_ids.push_back(c.kind + "/" + c.name);
    if (c.name == name && (kind.empty() || c.kind == kind)) matches.push_back(c);
  }
  if (matches.empty()) {
    if (!kind.empty()) registry.find(kind, name, "");  // throws with the nearest name
    std::vector<std::string> names;
    for (const PluginComponent& c : registry.components()) names.push_back(c.name);
    std::string near = nearest_name(name, names);
    std::string message = "unknown plugin '" + options.name + "'";
    if (!near.empty()) {
      for (const PluginComponent& c : registry.components()) {
        if (c.name == near) {
          message += " (did you mean " + c.kind + "/" + c.name + "?)";
          break;
        }
      }
    }
    throw UserError(message + "; `efflow plugins` lists them");
  }
  // A name shared by several kinds (ddpm is an objective and a sampler) describes each.
  for (size_t m = 0; m < matches.size(); ++m) {
    const PluginComponent& c = matches[m];
    if (m > 0) std::cout << "\n";
    std::cout << c.kind << "/" << c.name << ": " << c.summary << "\n";
    std::cout << "library: " << c.library_path << " (" << c.library_name << " " << c.library_version
              << ")\n";
    const std::vector<ParamSpec>& params = c.entry->params;
    if (params.empty()) {
      std::cout << "parameters: none\n";
      continue;
    }
    std::cout << "parameters:\n";
    // ALLOWED is the declared range or choices ("[1, 64]", "one of 'reference', 'paper'"),
    // empty when every value of the type is accepted.
    std::vector<std::vector<std::string>> rows = {{"  NAME", "TYPE", "DEFAULT", "ALLOWED", "DOC"}};
    for (const ParamSpec& spec : params) {
      rows.push_back({"  " + spec.name, param_type_name(spec.type),
                      param_value_string(spec.default_value), param_domain_string(spec), spec.doc});
    }
    print_table(rows);
  }
}

void setup_plugins(CLI::App& parent) {
  auto options = std::make_shared<PluginsOptions>();
  CLI::App* plugins =
      parent.add_subcommand("plugins", "List the plugins found (kind, name, version, library)");
  plugins->add_option("--kind", options->kind, "Only plugins of this kind (e.g. objective)");
  CLI::App* describe = plugins->add_subcommand(
      "describe", "Show a plugin's parameters: type, default, accepted values and a one-line doc");
  describe->add_option("name", options->name, "NAME, or KIND/NAME when several kinds share it")
      ->required();
  describe->callback([options] { describe_plugin(*options); });
  plugins->callback([options, describe] {
    if (!describe->parsed()) list_plugins(*options);
  });
}

}  // namespace

EFFLOW_COMMAND(setup_plugins);

}  // namespace efflow::app
