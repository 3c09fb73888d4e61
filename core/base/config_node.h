// ConfigNode: efflow's own tree of typed values (null, bool, int, double, string, list, map)
// in which configs, plugin blocks and policy bundles' component blocks live. Every node remembers
// the file and line it came from and its full key path, so that any error can name both. YAML
// is not known here: core/config reads YAML into these trees and writes them out, so that a
// library below config (the runtime of policy bundles) builds plugins from trees without
// yaml-cpp.
//
// Depends on: base/error.h, base/params.h.
#pragma once

#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include "efflow/base/error.h"
#include "efflow/base/params.h"
#include "efflow_export.h"

namespace efflow {

// A UserError whose message already names its file, line and key path (ConfigNode::fail and
// with_block_context in schema.h throw it), so that an enclosing block context passes it on
// unchanged instead of prefixing a second location.
class EFFLOW_EXPORT ConfigError : public UserError {
 public:
  using UserError::UserError;
};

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

  // Becomes `value` but keeps its own place in the tree (path), as a merge that replaces a
  // node needs.
  void replace_keeping_path(const ConfigNode& value);

  // Deep equality of values (ignores origin, line and path).
  bool same_value(const ConfigNode& other) const;

 private:
  friend class Config;
  friend class ConfigBuilder;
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

}  // namespace efflow
