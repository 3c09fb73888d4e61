// Config validation: section fields, plugin blocks and the experiment schema.
#include "efflow/registry/schema.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>

namespace efflow {

namespace {

// YAML reads .inf and .nan as doubles, but no parameter means anything by them: a learning rate
// of .inf trains to NaN, and NaN passes no bound check yet compares false everywhere after.
void require_finite(const ConfigNode& value, ParamType type) {
  auto check = [](const ConfigNode& number) {
    if (!std::isfinite(number.as_double())) {
      number.fail("expected a finite number, got " + number.text());
    }
  };
  if (type == ParamType::kDouble) check(value);
  if (type == ParamType::kDoubleList) {
    for (size_t i = 0; i < value.size(); ++i) check(value[i]);
  }
}

}  // namespace

std::string path_component_problem(const ParamValue& value) {
  const auto* text = std::get_if<std::string>(&value);
  if (text == nullptr) return "";  // the type check names a wrong type
  const std::string& name = *text;
  // Control characters are shown escaped, so that the message stays one line.
  std::string shown;
  for (char c : name) {
    if (std::iscntrl(static_cast<unsigned char>(c))) {
      char escaped[8];
      std::snprintf(escaped, sizeof escaped, "\\x%02x", static_cast<unsigned char>(c));
      shown += escaped;
    } else {
      shown += c;
    }
  }
  const std::string expected =
      "expected a plain name for a folder (no '/', '\\' or '..', at most 255 bytes), got '" +
      shown + "'";
  if (name.empty() || name == "." || name == ".." || name.size() > 255) return expected;
  for (char c : name) {
    if (c == '/' || c == '\\' || std::iscntrl(static_cast<unsigned char>(c))) return expected;
  }
  return "";
}

Params section_params(const ConfigNode& section, const std::vector<ParamSpec>& specs,
                      const std::vector<std::string>& other_keys) {
  if (!section.is_null() && !section.is_map()) {
    section.fail("expected a map of keys, got " + section.describe());
  }
  Params params;
  for (size_t i = 0; i < section.size(); ++i) {
    const std::string& key = section.key(i);
    if (std::find(other_keys.begin(), other_keys.end(), key) != other_keys.end()) continue;
    auto spec =
        std::find_if(specs.begin(), specs.end(), [&](const ParamSpec& s) { return s.name == key; });
    if (spec == specs.end()) section[i].fail(unknown_key_hint(key, specs, other_keys));
  }
  for (const ParamSpec& spec : specs) {
    if (const ConfigNode* value = section.find(spec.name)) {
      ParamValue typed = value->as_param(spec.type);
      require_finite(*value, spec.type);
      if (auto bad = check_param_domain(spec, typed)) {
        // A list element is named by its own node: "policy.x.hidden_dims[1]" at its line.
        (bad->element >= 0 ? (*value)[static_cast<size_t>(bad->element)] : *value)
            .fail(bad->message);
      }
      params.set(spec.name, std::move(typed));
    } else {
      std::optional<ParamValue> fallback = coerce_param_value(spec.default_value, spec.type);
      EFFLOW_CHECK(fallback.has_value())
          << "default of '" << spec.name << "' is not a " << param_type_name(spec.type);
      params.set(spec.name, *fallback);
    }
  }
  return params;
}

const std::string& plugin_type(const ConfigNode& block, const std::string& kind) {
  if (!block.is_map()) {
    block.fail("expected a " + kind + " block such as {type: NAME, ...}, got " + block.describe());
  }
  const ConfigNode* type = block.find("type");
  if (type == nullptr) block.fail("missing 'type' (the name of a " + kind + " plugin)");
  return type->as_string();
}

std::map<std::string, ParamValue> plugin_values(const ConfigNode& block) {
  std::map<std::string, ParamValue> values;
  for (size_t i = 0; i < block.size(); ++i) {
    const std::string& key = block.key(i);
    if (key == "type") continue;
    const ConfigNode& value = block[i];
    switch (value.kind()) {
      case ConfigNode::Kind::kBool:
        values[key] = value.as_bool();
        break;
      case ConfigNode::Kind::kInt:
        values[key] = value.as_int();
        break;
      case ConfigNode::Kind::kDouble:
        values[key] = value.as_double();
        break;
      case ConfigNode::Kind::kString:
        values[key] = value.as_string();
        break;
      case ConfigNode::Kind::kList: {
        bool all_int = true, all_number = true, all_string = true;
        for (size_t j = 0; j < value.size(); ++j) {
          ConfigNode::Kind k = value[j].kind();
          all_int = all_int && k == ConfigNode::Kind::kInt;
          all_number =
              all_number && (k == ConfigNode::Kind::kInt || k == ConfigNode::Kind::kDouble);
          all_string = all_string && k == ConfigNode::Kind::kString;
        }
        if (all_int) {
          values[key] = value.as_int_list();
        } else if (all_number) {
          values[key] = value.as_double_list();
        } else if (all_string) {
          values[key] = value.as_string_list();
        } else {
          value.fail("expected a list of numbers or of strings");
        }
        break;
      }
      default:
        value.fail("expected a number, bool, string or list, got " + value.describe());
    }
  }
  return values;
}

PluginChoice resolve_plugin(const Registry& registry, const std::string& kind,
                            const ConfigNode& block) {
  const std::string& type = plugin_type(block, kind);
  PluginChoice choice;
  choice.component = &registry.find(kind, type, block.at("type").where());
  choice.params = section_params(block, choice.component->entry->params, {"type"});
  return choice;
}

void fill_plugin_defaults(const Registry& registry, const std::string& kind, ConfigNode& block,
                          const std::vector<std::string>& other_keys) {
  std::vector<std::string> skipped = other_keys;
  skipped.push_back("type");
  const std::string& type = plugin_type(block, kind);
  const PluginComponent& component = registry.find(kind, type, block.at("type").where());
  const Params params = section_params(block, component.entry->params, skipped);
  for (const ParamSpec& spec : component.entry->params) {
    if (!block.has(spec.name))
      block.set(spec.name, ConfigNode::from_param(params.values().at(spec.name)));
  }
}

namespace {

bool is_key_path(const std::string& text) {
  if (text.empty()) return false;
  for (char c : text) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.' || c == '[' ||
          c == ']')) {
      return false;
    }
  }
  return true;
}

// The node at `dotted` ("a.b[2]") below `node`, or nullptr unless every part is present.
const ConfigNode* find_key_path(const ConfigNode& node, const std::string& dotted) {
  const ConfigNode* at = &node;
  size_t i = 0;
  while (at != nullptr && i < dotted.size()) {
    if (dotted[i] == '.') {
      ++i;
    } else if (dotted[i] == '[') {
      size_t close = dotted.find(']', i);
      if (close == std::string::npos || !at->is_list()) return nullptr;
      const std::string digits = dotted.substr(i + 1, close - i - 1);
      if (digits.empty() || digits.find_first_not_of("0123456789") != std::string::npos) {
        return nullptr;
      }
      const size_t index = std::stoul(digits);
      at = index < at->size() ? &(*at)[index] : nullptr;
      i = close + 1;
    } else {
      size_t end = dotted.find_first_of(".[", i);
      if (end == std::string::npos) end = dotted.size();
      at = at->is_map() ? at->find(dotted.substr(i, end - i)) : nullptr;
      i = end;
    }
  }
  return at;
}

bool starts_with(const std::string& text, const std::string& prefix) {
  return text.compare(0, prefix.size(), prefix) == 0;
}

}  // namespace

void rethrow_in_block(const ConfigNode& block, const UserError& error) {
  if (dynamic_cast<const ConfigError*>(&error) != nullptr) throw ConfigError(error.what());
  std::string message = error.what();
  const std::string& own = block.path();
  if (!own.empty() && starts_with(message, own + ": ")) {
    message.erase(0, own.size() + 2);
  } else if (!own.empty() && starts_with(message, own + ".")) {
    message.erase(0, own.size() + 1);
  }
  const ConfigNode* node = &block;
  while (node->is_map()) {
    const size_t colon = message.find(": ");
    if (colon == std::string::npos || !is_key_path(message.substr(0, colon))) break;
    const ConfigNode* key = find_key_path(*node, message.substr(0, colon));
    if (key == nullptr) break;
    node = key;
    message.erase(0, colon + 2);
  }
  node->fail(message);
}

// ---------------------------------------------------------------------------------------------

void ConfigSchema::claim(const std::string& key) {
  EFFLOW_CHECK(std::find(order_.begin(), order_.end(), key) == order_.end())
      << "config schema declares '" << key << "' twice";
  order_.push_back(key);
}

ConfigSchema& ConfigSchema::field(ParamSpec spec, FieldCheck check) {
  const std::string problem = param_spec_problem(spec);
  EFFLOW_CHECK(problem.empty()) << "config field '" << spec.name << "' " << problem;
  if (check) {
    const std::string bad_default = check(spec.default_value);
    EFFLOW_CHECK(bad_default.empty())
        << "config field '" << spec.name << "' default fails its check: " << bad_default;
  }
  claim(spec.name);
  if (check) checks_[spec.name] = std::move(check);
  fields_.push_back(std::move(spec));
  return *this;
}

void ConfigSchema::run_checks(const ConfigNode& node, const Params& params) const {
  for (const auto& [key, check] : checks_) {
    const ConfigNode* value = node.find(key);
    if (value == nullptr) continue;  // defaults were checked when the field was declared
    const std::string problem = check(params.values().at(key));
    if (!problem.empty()) value->fail(problem);
  }
}

ConfigSchema& ConfigSchema::section(const std::string& key, ConfigSchema schema) {
  claim(key);
  sections_.emplace(key, std::move(schema));
  return *this;
}

ConfigSchema& ConfigSchema::plugin(const std::string& key, const std::string& kind, bool required,
                                   std::string doc) {
  claim(key);
  plugins_[key] = PluginSlot{kind, required, std::move(doc)};
  return *this;
}

ConfigSchema& ConfigSchema::free_form(const std::string& key, std::string doc) {
  claim(key);
  free_form_[key] = std::move(doc);
  return *this;
}

std::vector<std::string> ConfigSchema::non_field_keys() const {
  std::vector<std::string> keys;
  for (const std::string& key : order_) {
    if (sections_.count(key) || plugins_.count(key) || free_form_.count(key)) keys.push_back(key);
  }
  return keys;
}

bool ConfigSchema::has_required() const {
  for (const auto& [key, slot] : plugins_) {
    if (slot.required) return true;
  }
  for (const auto& [key, schema] : sections_) {
    if (schema.has_required()) return true;
  }
  return false;
}

bool ConfigSchema::empty() const { return order_.empty(); }

std::vector<std::string> ConfigSchema::keys() const { return order_; }

void ConfigSchema::merge(const ConfigSchema& other) {
  for (const ParamSpec& spec : other.fields_) {
    auto check = other.checks_.find(spec.name);
    field(spec, check == other.checks_.end() ? FieldCheck() : check->second);
  }
  for (const auto& [key, schema] : other.sections_) section(key, schema);
  for (const auto& [key, slot] : other.plugins_) plugin(key, slot.kind, slot.required, slot.doc);
  for (const auto& [key, doc] : other.free_form_) free_form(key, doc);
}

void ConfigSchema::validate(const ConfigNode& node, const Registry* registry, bool partial) const {
  if (!node.is_null() && !node.is_map())
    node.fail("expected a map of keys, got " + node.describe());
  const std::vector<std::string> not_fields = non_field_keys();
  run_checks(node, section_params(node, fields_, not_fields));  // unknown keys, types, checks

  for (const auto& [key, schema] : sections_) {
    const ConfigNode* child = node.find(key);
    if (child != nullptr) {
      schema.validate(*child, registry, partial);
    } else if (!partial && schema.has_required()) {
      node.fail("missing '" + key + "' (" + (schema.doc().empty() ? "a section" : schema.doc()) +
                ")");
    }
  }
  for (const auto& [key, slot] : plugins_) {
    const ConfigNode* block = node.find(key);
    if (block == nullptr || block->is_null()) {
      if (slot.required && !partial) {
        node.fail("missing '" + key + "' (a " + slot.kind + " block such as {type: NAME, ...})");
      }
      continue;
    }
    if (partial && !block->has("type")) {
      continue;  // a fragment may set parameters of a block whose type comes from elsewhere
    } else if (registry != nullptr) {
      resolve_plugin(*registry, slot.kind, *block);
    } else {
      plugin_type(*block, slot.kind);
    }
  }
}

Params ConfigSchema::params(const ConfigNode& node) const {
  const std::vector<std::string> not_fields = non_field_keys();
  Params params = section_params(node, fields_, not_fields);
  run_checks(node, params);
  return params;
}

void ConfigSchema::fill_defaults(ConfigNode& node, const Registry& registry,
                                 const std::vector<std::string>& keep_absent) const {
  if (node.is_null()) node = ConfigNode::map();
  EFFLOW_CHECK(node.is_map()) << node.where() << ": fill_defaults of a " << node.describe();
  const Params p = params(node);
  for (const ParamSpec& spec : fields_) {
    if (!node.has(spec.name)) node.set(spec.name, ConfigNode::from_param(p.values().at(spec.name)));
  }
  for (const auto& [key, schema] : sections_) {
    ConfigNode* child = node.mutable_find(key);
    if (child == nullptr) {
      if (std::find(keep_absent.begin(), keep_absent.end(), key) != keep_absent.end()) continue;
      child = &node.set(key, ConfigNode::map());
    }
    schema.fill_defaults(*child, registry);
  }
  for (const auto& [key, slot] : plugins_) {
    ConfigNode* block = node.mutable_find(key);
    if (block != nullptr && !block->is_null()) fill_plugin_defaults(registry, slot.kind, *block);
  }
}

ConfigSchema& experiment_schema() {
  static ConfigSchema schema("an experiment config, as read by `efflow train`");
  return schema;
}

ConfigSectionRegistrar::ConfigSectionRegistrar(const std::string& key, ConfigSchema (*make)()) {
  if (key.empty()) {
    experiment_schema().merge(make());
  } else {
    experiment_schema().section(key, make());
  }
}

}  // namespace efflow
