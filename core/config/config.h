// YAML configs: loading, composition by `defaults:` lists, command-line overrides and a dump
// that reproduces the run. The tree is efflow's own (ConfigNode), so users of core never see
// yaml-cpp; every node remembers the file and line it came from and its full key path, so
// any error can name both.
//
// Composition: a file may start with `defaults: [base/train, policies/cfm_mlp]`. Each entry
// is another config file (".yaml" may be left out), found in the including file's folder,
// then in the nearest enclosing folder named `configs`, then in every folder of
// EFFLOW_CONFIG_PATH, then in efflow's own configs/ folder (the source tree's for a build-tree
// libefflow_core, <datadir>/efflow/configs for an installed one); "./" and "../" entries are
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
// Depends on: tensor/error.h, registry/params.h.
#pragma once

#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include "efflow/nn/params.h"
#include "efflow/tensor/error.h"
#include "efflow_export.h"

namespace efflow {

// A UserError whose message already names its file, line and key path (ConfigNode::fail and
// with_block_context in schema.h throw it), so that an enclosing block context passes it on
// unchanged instead of prefixing a second location.
class EFFLOW_EXPORT ConfigError : public UserError {
 public:
  using UserError::UserError;
};

class ConfigNode;
// Deep merge: keys of `over` replace or (maps into maps) merge into `base`, except that a map
// with a different `type:` replaces the map it overrides.
EFFLOW_EXPORT void merge_config(ConfigNode& base, const ConfigNode& over);

class EFFLOW_EXPORT ConfigNode {
 public:
  enum class Kind { kNull, kBool, kInt, kDouble, kString, kList, kMap };

  ConfigNode() = default;  // null
  static ConfigNode map();
  static ConfigNode list();
  static ConfigNode from_bool(bool value);
  static ConfigNode from_int(int64_t value);
  static ConfigNode from_double(double value);
  static ConfigNode from_string(std::string value);
  static ConfigNode from_param(const ParamValue& value);

  Kind kind() const { return kind_; }
  bool is_null() const { return kind_ == Kind::kNull; }
  bool is_map() const { return kind_ == Kind::kMap; }
  bool is_list() const { return kind_ == Kind::kList; }
  bool is_scalar() const { return !is_null() && !is_map() && !is_list(); }

  // Where the node is: full key path ("policy.sampler.nfe[1]", "" for the root), the file (or
  // command-line override) that set it and its line there (0 when unknown).
  const std::string& path() const { return path_; }
  const std::string& origin() const { return origin_; }
  int line() const { return line_; }
  // "file:line: path" (parts left out when unknown), the prefix of every message about it.
  std::string where() const;
  // Throws ConfigError (a UserError) "<where>: <message>".
  [[noreturn]] void fail(const std::string& message) const;

  // Maps (in file order) and lists. size() is 0 for null and scalars.
  size_t size() const { return children_.size(); }
  const ConfigNode& operator[](size_t index) const;  // list item or map value
  const std::string& key(size_t index) const;        // map key
  std::vector<std::string> keys() const;
  bool has(const std::string& key) const { return find(key) != nullptr; }
  // nullptr when absent (or when this node is null); fail()s when this is a list or scalar.
  const ConfigNode* find(const std::string& key) const;
  // The value at `key`; fail()s "missing key" when absent.
  const ConfigNode& at(const std::string& key) const;
  // Dotted path below this node ("policy.objective"); nullptr when any part is absent.
  const ConfigNode* find_path(const std::string& dotted) const;

  // Scalars, with messages naming where() and what was expected. as_double accepts ints.
  bool as_bool() const;
  int64_t as_int() const;
  double as_double() const;
  const std::string& as_string() const;
  const std::string& text() const { return text_; }  // a scalar as written ("" for others)
  std::vector<int64_t> as_int_list() const;
  std::vector<double> as_double_list() const;
  std::vector<std::string> as_string_list() const;
  ParamValue as_param(ParamType type) const;
  // Words for error messages: "int 3", "string 'abc'", "a map", "null".
  std::string describe() const;
  static const char* kind_name(Kind kind);

  // Editing. Children get their path from their parent; origin and line stay.
  ConfigNode& set(const std::string& key, ConfigNode value);  // adds or replaces
  bool erase(const std::string& key);
  void push_back(ConfigNode value);
  ConfigNode* mutable_find(const std::string& key);
  void set_origin(const std::string& origin, int line);  // this node only

  // Deep equality of values (ignores origin, line and path).
  bool same_value(const ConfigNode& other) const;

 private:
  friend class Config;
  friend class ConfigBuilder;
  friend void merge_config(ConfigNode& base, const ConfigNode& over);
  void assign_path(const std::string& path);
  // Adds a key the map does not have yet (callers check), keeping index_ in step.
  ConfigNode& append(const std::string& key, ConfigNode value);
  void reindex();

  Kind kind_ = Kind::kNull;
  std::string text_;
  bool bool_ = false;
  int64_t int_ = 0;
  double double_ = 0.0;
  std::vector<std::string> keys_;  // maps: keys_[i] names children_[i]
  std::vector<ConfigNode> children_;
  // Maps: key -> position in keys_, so that lookups, merges and the duplicate check stay
  // linear in the number of keys (configs come from users, and some are machine-made).
  std::unordered_map<std::string, size_t> index_;
  std::string path_;
  std::string origin_;
  int line_ = 0;
};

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
