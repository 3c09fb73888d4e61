// Typed plugin parameters: what a plugin declares it accepts (ParamSpec: type, default, doc and
// the accepted range or choices) and the validated values it is constructed with (Params).
// core/config turns YAML into Params, rejecting unknown keys, wrong types and values outside
// the declared domain with the key's full path.
//
// It sits in base/, the floor of every layer, so that the policy components (noise schedules,
// candidate selection options), the registry and config all share one notion of a parameter.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "efflow/base/error.h"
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

// The values a parameter accepts beyond its type; every part is optional and a list parameter
// applies it to each element. Declared with the named constructors,
//   {"group_order", ParamType::kInt, int64_t{8}, "N of C_N", ParamDomain::between(1, 64)}
//   {"delta_t", ParamType::kDouble, 0.01, "step", ParamDomain::above(0.0).and_below(1.0)}
//   {"form", ParamType::kString, std::string("reference"), "...",
//    ParamDomain::one_of({"reference", "paper"})}
// or with designated initializers ({.min = 1}); every member has a default so that both, and
// specs without a domain, stay warning-free.
struct ParamDomain {
  // Bounds of numbers (int, double and their lists), inclusive unless marked exclusive. A double
  // holds every int a parameter sensibly takes, so one representation serves both types.
  std::optional<double> min = {};
  std::optional<double> max = {};
  bool min_exclusive = false;
  bool max_exclusive = false;
  // The accepted strings (string and string list parameters), in the order messages list them.
  std::vector<std::string> choices = {};

  static ParamDomain at_least(double v) { return {.min = v}; }
  static ParamDomain above(double v) { return {.min = v, .min_exclusive = true}; }
  static ParamDomain at_most(double v) { return {.max = v}; }
  static ParamDomain below(double v) { return {.max = v, .max_exclusive = true}; }
  static ParamDomain between(double lo, double hi) { return {.min = lo, .max = hi}; }
  static ParamDomain one_of(std::vector<std::string> choices) {
    return {.choices = std::move(choices)};
  }
  // An upper bound added to a lower one: ParamDomain::at_least(0.0).and_below(1.0) is [0, 1).
  ParamDomain and_at_most(double v) const {
    ParamDomain d = *this;
    d.max = v;
    d.max_exclusive = false;
    return d;
  }
  ParamDomain and_below(double v) const {
    ParamDomain d = and_at_most(v);
    d.max_exclusive = true;
    return d;
  }
  bool empty() const { return !min && !max && choices.empty(); }
};

// Part of the plugin ABI (plugin_abi.h): a change of its layout needs a new ABI version.
struct ParamSpec {
  std::string name;
  ParamType type;
  ParamValue default_value;
  std::string doc;  // one line
  ParamDomain domain = {};
};

// The domain in words for `efflow plugins describe`: "[1, 64]", "(0.0, 1.0)", ">= 1",
// "one of 'reference', 'paper'", or "" when any value of the type is accepted.
EFFLOW_EXPORT std::string param_domain_string(const ParamSpec& spec);

// A value outside its parameter's domain: `element` is the offending list index (-1 for a
// scalar) and `message` reads "expected an int in [1, 64], got 0" (no key; callers add it).
struct ParamDomainViolation {
  int64_t element = -1;
  std::string message;
};
// `value` must already have spec.type (coerce_param_value); nullopt when it is accepted. A string
// list never repeats a name, whatever its domain (its names are keys, cameras, ...).
EFFLOW_EXPORT std::optional<ParamDomainViolation> check_param_domain(const ParamSpec& spec,
                                                                     const ParamValue& value);

// What is wrong with a declaration, or "": a default that is not of its type or outside its
// domain, bounds on a non-number, choices on a non-string, or bounds that admit nothing.
EFFLOW_EXPORT std::string param_spec_problem(const ParamSpec& spec);

// "unknown key (did you mean X?)" or "unknown key (expected one of: ...)" for a key that is
// none of `specs` (nor of `extra_keys`, e.g. "type" of a plugin block).
EFFLOW_EXPORT std::string unknown_key_hint(const std::string& key,
                                           const std::vector<ParamSpec>& specs,
                                           const std::vector<std::string>& extra_keys);

// Levenshtein-nearest candidate within a small distance, or "" (for "did you mean" hints).
EFFLOW_EXPORT std::string nearest_name(const std::string& given,
                                       const std::vector<std::string>& candidates);

// Parameter values after validation: every declared parameter is present (defaults filled in).
class EFFLOW_EXPORT Params {
 public:
  Params() = default;
  // Fills in defaults for missing keys; throws UserError naming the key's full path below
  // `context` (e.g. "policy.objective.form") for unknown keys, wrong types and values outside
  // the declared domain ("policy.objective.form: expected one of 'reference', 'paper', got
  // 'x'"; list elements as "hidden_dims[1]").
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
