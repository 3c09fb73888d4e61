// Typed plugin parameters: what a plugin declares it accepts (ParamSpec) and the validated
// values it is constructed with (Params). core/config turns YAML into Params, rejecting
// unknown keys and wrong types with the key's full path.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "efflow/tensor/error.h"
#include "efflow_export.h"

namespace efflow {

enum class ParamType { kBool, kInt, kDouble, kString, kIntList, kDoubleList, kStringList };
EFFLOW_EXPORT const char* param_type_name(ParamType type);

using ParamValue = std::variant<bool, int64_t, double, std::string, std::vector<int64_t>,
                                std::vector<double>, std::vector<std::string>>;
EFFLOW_EXPORT std::string param_value_string(const ParamValue& value);  // YAML-like text
EFFLOW_EXPORT ParamType param_value_type(const ParamValue& value);
// `value` as `type`, or nullopt. The only conversions: int -> double, int list -> double list,
// and an empty list of one element type -> an empty list of another.
EFFLOW_EXPORT std::optional<ParamValue> coerce_param_value(const ParamValue& value, ParamType type);
// Shortest text that reads back as the same double, always with a '.' or exponent ("1.0").
EFFLOW_EXPORT std::string format_double(double value);
// "policy.objective" + "delta_t" -> "policy.objective.delta_t" (either side may be empty).
EFFLOW_EXPORT std::string join_key_path(const std::string& context, const std::string& key);

struct ParamSpec {
  std::string name;
  ParamType type;
  ParamValue default_value;
  std::string doc;  // one line
};

// "unknown key (did you mean X?)" or "unknown key (expected one of: ...)" for a key that is
// none of `specs` (nor of `extra_keys`, e.g. "type" of a plugin block).
EFFLOW_EXPORT std::string unknown_key_hint(const std::string& key,
                                           const std::vector<ParamSpec>& specs,
                                           const std::vector<std::string>& extra_keys);

// Parameter values after validation: every declared parameter is present (defaults filled in).
class EFFLOW_EXPORT Params {
 public:
  Params() = default;
  // Fills in defaults for missing keys; throws UserError naming `context` (e.g.
  // "policy.objective") for unknown keys or wrong types.
  static Params validated(const std::vector<ParamSpec>& specs,
                          const std::map<std::string, ParamValue>& given,
                          const std::string& context);

  bool has(const std::string& name) const { return values_.count(name) > 0; }
  bool get_bool(const std::string& name) const;
  int64_t get_int(const std::string& name) const;
  double get_double(const std::string& name) const;  // ints are accepted as doubles
  const std::string& get_string(const std::string& name) const;
  std::vector<int64_t> get_int_list(const std::string& name) const;
  std::vector<double> get_double_list(const std::string& name) const;
  std::vector<std::string> get_string_list(const std::string& name) const;

  void set(const std::string& name, ParamValue value) { values_[name] = std::move(value); }
  const std::map<std::string, ParamValue>& values() const { return values_; }

 private:
  const ParamValue& at(const std::string& name) const;
  std::map<std::string, ParamValue> values_;
};

}  // namespace efflow
