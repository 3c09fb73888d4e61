// Typed plugin parameters: type names, value printing, coercion and validation.
#include "efflow/base/params.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <set>
#include <sstream>
#include <vector>

namespace efflow {

const char* param_type_name(ParamType type) {
  switch (type) {
    case ParamType::kBool:
      return "bool";
    case ParamType::kInt:
      return "int";
    case ParamType::kDouble:
      return "double";
    case ParamType::kString:
      return "string";
    case ParamType::kIntList:
      return "int list";
    case ParamType::kDoubleList:
      return "double list";
    case ParamType::kStringList:
      return "string list";
  }
  return "?";
}

ParamType param_value_type(const ParamValue& value) {
  switch (value.index()) {
    case 0:
      return ParamType::kBool;
    case 1:
      return ParamType::kInt;
    case 2:
      return ParamType::kDouble;
    case 3:
      return ParamType::kString;
    case 4:
      return ParamType::kIntList;
    case 5:
      return ParamType::kDoubleList;
    default:
      return ParamType::kStringList;
  }
}

std::string format_double(double value) {
  if (std::isnan(value)) return ".nan";
  if (std::isinf(value)) return value > 0 ? ".inf" : "-.inf";
  char buffer[64];
  auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  std::string text(buffer, result.ptr);
  // Keep a double recognisable as one when it is written back as YAML.
  if (text.find_first_of(".e") == std::string::npos) text += ".0";
  return text;
}

namespace {

std::string quote_if_empty(const std::string& s) { return s.empty() ? "\"\"" : s; }

template <class T, class F>
std::string list_string(const std::vector<T>& items, F format) {
  std::string out = "[";
  for (size_t i = 0; i < items.size(); ++i) {
    if (i > 0) out += ", ";
    out += format(items[i]);
  }
  return out + "]";
}

}  // namespace

std::string param_value_string(const ParamValue& value) {
  switch (value.index()) {
    case 0:
      return std::get<bool>(value) ? "true" : "false";
    case 1:
      return std::to_string(std::get<int64_t>(value));
    case 2:
      return format_double(std::get<double>(value));
    case 3:
      return quote_if_empty(std::get<std::string>(value));
    case 4:
      return list_string(std::get<std::vector<int64_t>>(value),
                         [](int64_t v) { return std::to_string(v); });
    case 5:
      return list_string(std::get<std::vector<double>>(value), format_double);
    default:
      return list_string(std::get<std::vector<std::string>>(value), quote_if_empty);
  }
}

std::optional<ParamValue> coerce_param_value(const ParamValue& value, ParamType type) {
  ParamType have = param_value_type(value);
  if (have == type) return value;
  // The only implicit conversions: ints where doubles are expected (YAML writes 1 for 1.0),
  // and an empty list of any element type.
  if (type == ParamType::kDouble && have == ParamType::kInt) {
    return ParamValue(static_cast<double>(std::get<int64_t>(value)));
  }
  if (type == ParamType::kDoubleList && have == ParamType::kIntList) {
    const auto& ints = std::get<std::vector<int64_t>>(value);
    return ParamValue(std::vector<double>(ints.begin(), ints.end()));
  }
  bool is_empty_list = (have == ParamType::kIntList && std::get<4>(value).empty()) ||
                       (have == ParamType::kDoubleList && std::get<5>(value).empty()) ||
                       (have == ParamType::kStringList && std::get<6>(value).empty());
  if (is_empty_list) {
    if (type == ParamType::kIntList) return ParamValue(std::vector<int64_t>{});
    if (type == ParamType::kDoubleList) return ParamValue(std::vector<double>{});
    if (type == ParamType::kStringList) return ParamValue(std::vector<std::string>{});
  }
  return std::nullopt;
}

std::string join_key_path(const std::string& context, const std::string& key) {
  if (context.empty()) return key;
  if (key.empty()) return context;
  return context + "." + key;
}

std::string unknown_key_hint(const std::string& key, const std::vector<ParamSpec>& specs,
                             const std::vector<std::string>& extra_keys) {
  std::vector<std::string> names;
  for (const ParamSpec& spec : specs) names.push_back(spec.name);
  names.insert(names.end(), extra_keys.begin(), extra_keys.end());
  std::string near = nearest_name(key, names);
  if (!near.empty()) return "unknown key (did you mean " + near + "?)";
  if (names.empty()) return "unknown key (this takes no parameters)";
  std::string all;
  for (size_t i = 0; i < names.size(); ++i) all += (i ? ", " : "") + names[i];
  return "unknown key (expected one of: " + all + ")";
}

namespace {

bool is_number_type(ParamType type) {
  return type == ParamType::kInt || type == ParamType::kDouble || type == ParamType::kIntList ||
         type == ParamType::kDoubleList;
}
bool is_string_type(ParamType type) {
  return type == ParamType::kString || type == ParamType::kStringList;
}
bool is_int_type(ParamType type) { return type == ParamType::kInt || type == ParamType::kIntList; }

// A bound as the parameter's type reads: "64" for ints, "64.0" for doubles.
std::string bound_string(double bound, ParamType type) {
  if (is_int_type(type) && std::isfinite(bound) && bound == std::floor(bound) &&
      std::abs(bound) < 9.0e15) {
    return std::to_string(static_cast<int64_t>(bound));
  }
  return format_double(bound);
}

bool within_bounds(const ParamDomain& d, double v) {
  // Written as "v is accepted" so that NaN fails every bound.
  if (d.min && !(d.min_exclusive ? v > *d.min : v >= *d.min)) return false;
  if (d.max && !(d.max_exclusive ? v < *d.max : v <= *d.max)) return false;
  return true;
}

std::string expectation(const ParamSpec& spec) {
  if (!spec.domain.choices.empty()) return "expected " + param_domain_string(spec);
  // "an int in [1, 64]" for intervals, "an int >= 1" for one bound.
  const bool interval = spec.domain.min && spec.domain.max;
  return std::string("expected ") + (is_int_type(spec.type) ? "an int " : "a double ") +
         (interval ? "in " : "") + param_domain_string(spec);
}

}  // namespace

std::string param_domain_string(const ParamSpec& spec) {
  const ParamDomain& d = spec.domain;
  if (!d.choices.empty()) {
    std::string out = "one of ";
    for (size_t i = 0; i < d.choices.size(); ++i) out += (i ? ", '" : "'") + d.choices[i] + "'";
    return out;
  }
  if (d.min && d.max) {
    return std::string(d.min_exclusive ? "(" : "[") + bound_string(*d.min, spec.type) + ", " +
           bound_string(*d.max, spec.type) + (d.max_exclusive ? ")" : "]");
  }
  if (d.min) return std::string(d.min_exclusive ? "> " : ">= ") + bound_string(*d.min, spec.type);
  if (d.max) return std::string(d.max_exclusive ? "< " : "<= ") + bound_string(*d.max, spec.type);
  return "";
}

std::optional<ParamDomainViolation> check_param_domain(const ParamSpec& spec,
                                                       const ParamValue& value) {
  const ParamDomain& d = spec.domain;
  // A string list names things (observation keys, cameras): a name given twice would be
  // encoded, or weighted, twice, so it is refused whatever the domain.
  if (const auto* ss = std::get_if<std::vector<std::string>>(&value)) {
    for (size_t k = 1; k < ss->size(); ++k) {
      const auto first = std::find(ss->begin(), ss->begin() + k, (*ss)[k]);
      if (first != ss->begin() + k) {
        return ParamDomainViolation{static_cast<int64_t>(k),
                                    "'" + (*ss)[k] + "' is already element " +
                                        std::to_string(first - ss->begin()) +
                                        " (each name at most once)"};
      }
    }
  }
  if (d.empty()) return std::nullopt;
  auto number = [&](double v, const std::string& text,
                    int64_t element) -> std::optional<ParamDomainViolation> {
    // A bounded number is a finite one: .inf and .nan mean nothing to any parameter.
    const bool bounded = d.min || d.max;
    if (within_bounds(d, v) && (!bounded || std::isfinite(v))) return std::nullopt;
    return ParamDomainViolation{element, expectation(spec) + ", got " + text};
  };
  auto choice = [&](const std::string& v, int64_t element) -> std::optional<ParamDomainViolation> {
    if (d.choices.empty() || std::find(d.choices.begin(), d.choices.end(), v) != d.choices.end()) {
      return std::nullopt;
    }
    return ParamDomainViolation{element, expectation(spec) + ", got '" + v + "'"};
  };
  if (const auto* i = std::get_if<int64_t>(&value)) {
    return number(static_cast<double>(*i), std::to_string(*i), -1);
  }
  if (const auto* x = std::get_if<double>(&value)) return number(*x, format_double(*x), -1);
  if (const auto* s = std::get_if<std::string>(&value)) return choice(*s, -1);
  if (const auto* is = std::get_if<std::vector<int64_t>>(&value)) {
    for (size_t k = 0; k < is->size(); ++k) {
      const int64_t v = (*is)[k];
      if (auto bad = number(static_cast<double>(v), std::to_string(v), static_cast<int64_t>(k))) {
        return bad;
      }
    }
  }
  if (const auto* xs = std::get_if<std::vector<double>>(&value)) {
    for (size_t k = 0; k < xs->size(); ++k) {
      if (auto bad = number((*xs)[k], format_double((*xs)[k]), static_cast<int64_t>(k))) {
        return bad;
      }
    }
  }
  if (const auto* ss = std::get_if<std::vector<std::string>>(&value)) {
    for (size_t k = 0; k < ss->size(); ++k) {
      if (auto bad = choice((*ss)[k], static_cast<int64_t>(k))) return bad;
    }
  }
  return std::nullopt;
}

std::string param_spec_problem(const ParamSpec& spec) {
  std::optional<ParamValue> fallback = coerce_param_value(spec.default_value, spec.type);
  if (!fallback) {
    return std::string("declared ") + param_type_name(spec.type) + " but its default is a " +
           param_type_name(param_value_type(spec.default_value));
  }
  const ParamDomain& d = spec.domain;
  if ((d.min || d.max) && !is_number_type(spec.type)) {
    return std::string("declares bounds but is of type ") + param_type_name(spec.type);
  }
  if (!d.choices.empty() && !is_string_type(spec.type)) {
    return std::string("declares choices but is of type ") + param_type_name(spec.type);
  }
  if (d.min && d.max &&
      (*d.min > *d.max || (*d.min == *d.max && (d.min_exclusive || d.max_exclusive)))) {
    return "its bounds " + param_domain_string(spec) + " admit no value";
  }
  if (auto bad = check_param_domain(spec, *fallback)) {
    return "its default " + param_value_string(*fallback) + " is outside its domain (" +
           (bad->element >= 0 ? "element " + std::to_string(bad->element) + ": " : "") +
           bad->message + ")";
  }
  return "";
}

Params Params::validated(const std::vector<ParamSpec>& specs,
                         const std::map<std::string, ParamValue>& given,
                         const std::string& context) {
  std::map<std::string, const ParamSpec*> by_name;
  for (const ParamSpec& spec : specs) by_name[spec.name] = &spec;
  for (const auto& [key, value] : given) {
    if (by_name.count(key) == 0) {
      throw UserError(join_key_path(context, key) + ": " + unknown_key_hint(key, specs, {}));
    }
  }
  Params params;
  for (const ParamSpec& spec : specs) {
    auto it = given.find(spec.name);
    if (it == given.end()) {
      const std::string problem = param_spec_problem(spec);
      EFFLOW_CHECK(problem.empty()) << "parameter '" << spec.name << "' " << problem;
      params.set(spec.name, *coerce_param_value(spec.default_value, spec.type));
      continue;
    }
    std::optional<ParamValue> value = coerce_param_value(it->second, spec.type);
    const std::string key = join_key_path(context, spec.name);
    if (!value) {
      throw UserError(key + ": expected " + param_type_name(spec.type) + ", got " +
                      param_type_name(param_value_type(it->second)) + " " +
                      param_value_string(it->second));
    }
    if (auto bad = check_param_domain(spec, *value)) {
      throw UserError(key + (bad->element >= 0 ? "[" + std::to_string(bad->element) + "]" : "") +
                      ": " + bad->message);
    }
    params.set(spec.name, *value);
  }
  return params;
}

const ParamValue& Params::at(const std::string& name) const {
  auto it = values_.find(name);
  EFFLOW_CHECK(it != values_.end())
      << "parameter '" << name << "' was read but is not declared in the plugin's ParamSpecs";
  return it->second;
}

namespace {
template <class T>
const T& typed(const ParamValue& value, const std::string& name, ParamType wanted) {
  const T* p = std::get_if<T>(&value);
  EFFLOW_CHECK(p != nullptr) << "parameter '" << name << "' holds a "
                             << param_type_name(param_value_type(value)) << ", read as "
                             << param_type_name(wanted);
  return *p;
}
}  // namespace

bool Params::get_bool(const std::string& name) const {
  return typed<bool>(at(name), name, ParamType::kBool);
}
int64_t Params::get_int(const std::string& name) const {
  return typed<int64_t>(at(name), name, ParamType::kInt);
}
double Params::get_double(const std::string& name) const {
  const ParamValue& value = at(name);
  if (const auto* i = std::get_if<int64_t>(&value)) return static_cast<double>(*i);
  return typed<double>(value, name, ParamType::kDouble);
}
const std::string& Params::get_string(const std::string& name) const {
  return typed<std::string>(at(name), name, ParamType::kString);
}
std::vector<int64_t> Params::get_int_list(const std::string& name) const {
  return typed<std::vector<int64_t>>(at(name), name, ParamType::kIntList);
}
std::vector<double> Params::get_double_list(const std::string& name) const {
  const ParamValue& value = at(name);
  if (const auto* ints = std::get_if<std::vector<int64_t>>(&value)) {
    return std::vector<double>(ints->begin(), ints->end());
  }
  return typed<std::vector<double>>(value, name, ParamType::kDoubleList);
}
std::vector<std::string> Params::get_string_list(const std::string& name) const {
  return typed<std::vector<std::string>>(at(name), name, ParamType::kStringList);
}

namespace {
// Optimal string alignment distance (Levenshtein plus swaps of neighbours, the commonest
// typo: "stpes"), case-insensitive.
size_t edit_distance(const std::string& a, const std::string& b) {
  auto same = [&](size_t i, size_t j) {
    return std::tolower(static_cast<unsigned char>(a[i])) ==
           std::tolower(static_cast<unsigned char>(b[j]));
  };
  std::vector<std::vector<size_t>> d(a.size() + 1, std::vector<size_t>(b.size() + 1));
  for (size_t i = 0; i <= a.size(); ++i) d[i][0] = i;
  for (size_t j = 0; j <= b.size(); ++j) d[0][j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    for (size_t j = 1; j <= b.size(); ++j) {
      d[i][j] = std::min(
          {d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + (same(i - 1, j - 1) ? 0 : 1)});
      if (i > 1 && j > 1 && same(i - 1, j - 2) && same(i - 2, j - 1)) {
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
      }
    }
  }
  return d[a.size()][b.size()];
}
}  // namespace

std::string nearest_name(const std::string& given, const std::vector<std::string>& candidates) {
  // A third of the length, at least 1 and at most 3 edits: close enough to be a typo, far
  // enough apart not to suggest unrelated names.
  const size_t limit = std::clamp<size_t>(given.size() / 3, 1, 3);
  std::string best;
  size_t best_distance = limit + 1;
  for (const std::string& candidate : candidates) {
    size_t distance = edit_distance(given, candidate);
    if (distance < best_distance) {
      best_distance = distance;
      best = candidate;
    }
  }
  return best;
}

}  // namespace efflow
