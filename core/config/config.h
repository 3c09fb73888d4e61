// YAML configs: loading, composition by `defaults:` lists, command-line overrides and a dump
// that reproduces the run. The tree is efflow's own (ConfigNode), so users of core never see
// yaml-cpp; every node remembers the file and line it came from and its full key path, so
// any error can name both.
//
// Composition: a file may start with `defaults: [base/train, policies/cfm_mlp]`. Each entry
// is another config file (".yaml" may be left out), found in the including file's folder,
// then in the nearest enclosing folder named `configs`, then in every folder of
// EFFLOW_CONFIG_PATH, then in efflow's own configs/ folder (the source tree's for a build-tree
// libefflow_config, <datadir>/efflow/configs for an installed one); "./" and "../" entries are
// relative to the including file only. Later entries override earlier ones and the file
// itself overrides its defaults. Maps merge key by key; anything else is replaced, and a map
// whose `type:` differs from the one it overrides replaces it whole (a different plugin does
// not inherit the old plugin's parameters).
//
// Overrides `a.b.c=VALUE` are applied after composition; VALUE is YAML (`2000` is an int,
// `[1,3,5]` a list, `{type: fabo}` a map, `"5"` a string) and merges like a file would.
// Setting `a.b.type` alone (`policy.velocity_field.type=mlp`) keeps the other keys of a.b:
// validation then checks them against the new plugin and refuses, by name, any it does not
// declare, so that nothing set for the old plugin is dropped without a word.
//
// Depends on: base/config_node.h (the tree), base/error.h, base/params.h; yaml-cpp in config.cc
// only.
#pragma once

#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include "efflow/base/config_node.h"
#include "efflow/base/error.h"
#include "efflow/base/params.h"
#include "efflow_export.h"

namespace efflow {

// Deep merge: keys of `over` replace or (maps into maps) merge into `base`, except that a map
// with a different `type:` replaces the map it overrides.
EFFLOW_EXPORT void merge_config(ConfigNode& base, const ConfigNode& over);

struct ConfigLoadOptions {
  // Searched for `defaults:` entries after the including file's folder and the enclosing
  // `configs` folder, before EFFLOW_CONFIG_PATH.
  std::vector<std::string> search_dirs;
};

// Config groups (hydra's convention). The rule for names: a group is singular on the command
// line and its folder is the plural (`task=` -> configs/tasks/, `policy=` -> configs/policies/;
// `obs=` -> configs/obs/, the observation kind, has one form). An override `task=NAME` (a bare
// name, no dots) selects tasks/NAME.yaml in place of the `defaults:` entry under tasks/.
// Group defaults: a `defaults:` entry "tasks/NAME" of any file of the composition chooses the
// group, a file's choice wins over those of the files it includes (so a user's file may list
// `defaults: [experiments/bullet_state, tasks/lift_d1]` and inherit obs/state), the command line
// over all; the chosen file is merged once, where the group is first named. A `defaults:`
// entry may name a group's choice as `${task}`, `${policy}` or `${obs}` (`defaults:
// ["../networks/equi_${obs}"]`, quoted in a flow list, where braces are YAML's), so that one
// policy file picks the network that fits the observations. Returns the folder of a group key,
// "" for other keys.
EFFLOW_EXPORT std::string config_group_folder(const std::string& key);

// The config file `name` names (a string node: its where() is the message's prefix), found as
// a `defaults:` entry of `including_file` would be (see the top of this file); ConfigError
// listing the folders looked in, with a near name, when there is none.
EFFLOW_EXPORT std::string find_config_file(const ConfigNode& name,
                                           const std::string& including_file,
                                           const ConfigLoadOptions& options = {});

class EFFLOW_EXPORT Config {
 public:
  Config() : root_(ConfigNode::map()) {}
  // Reads `path` with its defaults (recursively) and applies `overrides` (each "a.b=VALUE", or
  // a config-group choice "task=NAME", see config_group_folder).
  static Config load(const std::string& path, const std::vector<std::string>& overrides = {},
                     const ConfigLoadOptions& options = {});
  // One YAML document, no `defaults:` resolution; `origin` names it in messages.
  static Config parse(const std::string& yaml_text, const std::string& origin);

  void apply_override(const std::string& assignment);

  const ConfigNode& root() const { return root_; }
  ConfigNode& mutable_root() { return root_; }
  const ConfigNode* find(const std::string& dotted) const { return root_.find_path(dotted); }
  const ConfigNode& at(const std::string& dotted) const;  // fail()s naming the missing part

  // The resolved config as YAML: no `defaults:`, so it can be loaded again on its own and
  // gives the same config. `header` lines are written first as comments.
  std::string to_yaml(const std::vector<std::string>& header = {}) const;
  void save(const std::string& path, const std::vector<std::string>& header = {}) const;
  // Files read (in merge order) and overrides applied, for the dump header and run records.
  const std::vector<std::string>& sources() const { return sources_; }

 private:
  ConfigNode root_;
  std::vector<std::string> sources_;
};

// YAML text of one node (e.g. a section), as in Config::to_yaml.
EFFLOW_EXPORT std::string config_node_to_yaml(const ConfigNode& node);

}  // namespace efflow
