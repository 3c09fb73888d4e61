// Validation of configs: sections of typed fields (the same ParamSpec plugins use), plugin
// blocks (`{type: NAME, ...params}`) checked against the registry, and the process-wide
// experiment schema that core units extend with their own sections.
//
// Every error is one line naming the file, line and full key path and what was expected, e.g.
//   configs/experiments/toy_fabo.yaml:14: policy.objective.delta_tt: unknown key (did you mean
//   delta_t?)
//
// Depends on: base/config_node.h, registry/registry.h.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <new>
#include <string>
#include <utility>
#include <vector>

#include "efflow/base/config_node.h"
#include "efflow/base/params.h"
#include "efflow/registry/registry.h"
#include "efflow_export.h"

namespace efflow {

// The fields of `section` (a map, or null/absent for "all defaults") as Params: unknown keys
// and wrong types fail naming the key; missing fields get their defaults. Keys listed in
// `other_keys` are skipped (e.g. "type" of a plugin block, or sub-sections checked elsewhere).
EFFLOW_EXPORT Params section_params(const ConfigNode& section, const std::vector<ParamSpec>& specs,
                                    const std::vector<std::string>& other_keys = {});

// A plugin block: `type:` names the plugin, the other keys are its parameters.
EFFLOW_EXPORT const std::string& plugin_type(const ConfigNode& block, const std::string& kind);
// The block's parameters as typed values, types as YAML wrote them (before any validation).
EFFLOW_EXPORT std::map<std::string, ParamValue> plugin_values(const ConfigNode& block);
// The registry component named by `type:` (unknown name: fails naming the `type` key and the
// nearest known name), with the block's parameters validated against its ParamSpecs.
struct PluginChoice {
  const PluginComponent* component = nullptr;
  Params params;
};
EFFLOW_EXPORT PluginChoice resolve_plugin(const Registry& registry, const std::string& kind,
                                          const ConfigNode& block);
// Adds to a plugin block every parameter its plugin declares and the block leaves out, at its
// default (after the block's own keys), so that a saved config says what the run used even
// when a plugin's defaults change later. Keys in `other_keys` are the caller's (e.g. a task's
// `variant`). Validates the block as resolve_plugin does.
EFFLOW_EXPORT void fill_plugin_defaults(const Registry& registry, const std::string& kind,
                                        ConfigNode& block,
                                        const std::vector<std::string>& other_keys = {});

// Rethrows a UserError raised on behalf of `block` (a plugin's factory or build(), options read
// from a section) as a ConfigError naming where it comes from: "<file>:<line>: <path>: <message>".
// A message that starts with keys the block sets ("group_order: ...", "velocity_field: ...",
// "hidden_dims[1]: ...") is placed at that key instead, with the key's own line and full path
// ("exp.yaml:9: policy.velocity_field.group_order: ..."), descending through nested blocks; a
// key the block leaves at its default stays in the message after the block's path. A message
// that begins with the block's own path ("policy: ...") does not get it twice, and a
// ConfigError (already located) passes unchanged.
[[noreturn]] EFFLOW_EXPORT void rethrow_in_block(const ConfigNode& block, const UserError& error);

// Runs f() and returns what it returns; a UserError it throws goes through rethrow_in_block.
//   e.policy = with_block_context(config.at("policy"), [&] { return std::make_unique<Policy>(
//       std::move(components), shapes, rng); });
// An allocation that fails while a block is being built is almost always a size the block
// asked for (hidden_dims: [100000000000]), so it is reported there as bad input too.
template <class F>
decltype(auto) with_block_context(const ConfigNode& block, F&& f) {
  try {
    return std::forward<F>(f)();
  } catch (const UserError& error) {
    rethrow_in_block(block, error);
  } catch (const std::bad_alloc&) {
    rethrow_in_block(block, UserError("out of memory while building it: a size in it (widths, "
                                      "counts, batch size) is too large for this machine"));
  }
}

// Creates the plugin a block names, e.g. create_plugin<Objective>(registry, config.at(
// "policy.objective")). Errors from the plugin's factory are placed in the block
// (with_block_context), e.g. "exp.yaml:4: policy.objective.delta_t: must be < eps".
// `label`, when given, receives the component's PluginComponent::label() for later messages.
template <class Interface>
std::shared_ptr<Interface> create_plugin(const Registry& registry, const ConfigNode& block,
                                         std::string* label = nullptr) {
  PluginChoice choice = resolve_plugin(registry, Interface::kKind, block);
  if (label) *label = choice.component->label();
  return std::static_pointer_cast<Interface>(with_block_context(
      block, [&] { return registry.instantiate(*choice.component, choice.params, ""); }));
}

// A condition on a field's value beyond its type and ParamDomain: "" when the value is
// accepted, otherwise what was expected, which validation reports at the key's file and line.
using FieldCheck = std::function<std::string(const ParamValue& value)>;

// FieldCheck for a string that becomes one file or folder name inside a directory efflow
// writes (the run name of runs/<name>/<timestamp>): not empty, not '.' or '..', no '/' or '\',
// no control characters and at most 255 bytes, so it cannot lead out of that directory.
EFFLOW_EXPORT std::string path_component_problem(const ParamValue& value);

// The shape of one config map: typed fields with defaults, nested sections, plugin blocks and
// free-form entries. validate() rejects every key the schema does not name, and double fields
// (and double list elements) that are not finite (.inf, .nan).
class EFFLOW_EXPORT ConfigSchema {
 public:
  explicit ConfigSchema(std::string doc = "") : doc_(std::move(doc)) {}

  // `check`, when given, runs on the value after its type and domain were accepted.
  ConfigSchema& field(ParamSpec spec, FieldCheck check = {});
  ConfigSchema& section(const std::string& key, ConfigSchema schema);
  // A `{type: NAME, ...}` block for a plugin of `kind`; `required` blocks must be present.
  ConfigSchema& plugin(const std::string& key, const std::string& kind, bool required,
                       std::string doc = "");
  // A key whose value is not checked here (its owner validates it).
  ConfigSchema& free_form(const std::string& key, std::string doc = "");

  // Checks `node` (null counts as an empty map). With a registry, plugin blocks are checked
  // against the named plugin's parameters; without one, only their `type:` is. `partial`
  // (a fragment meant as a default for other files) lets required blocks be missing.
  void validate(const ConfigNode& node, const Registry* registry, bool partial = false) const;
  // The typed fields of `node` with defaults filled in (sections and plugin blocks skipped).
  Params params(const ConfigNode& node) const;
  // Writes into `node` (a map; null becomes one) every field it leaves out at its default and
  // the defaults of the plugin blocks it has (fill_plugin_defaults); sections it has are filled
  // likewise, and absent ones are added filled unless listed in `keep_absent` (top-level keys
  // only: e.g. `data`, which a toy experiment must not have). A plugin block that is absent
  // stays absent (its absence means something: the objective's default sampler). `node` must
  // have passed validate().
  void fill_defaults(ConfigNode& node, const Registry& registry,
                     const std::vector<std::string>& keep_absent = {}) const;

  const std::string& doc() const { return doc_; }
  const std::vector<ParamSpec>& fields() const { return fields_; }
  const std::map<std::string, ConfigSchema>& sections() const { return sections_; }
  bool empty() const;
  // Whether a required plugin block sits in this schema or below (an absent section that has
  // one is itself missing).
  bool has_required() const;
  // Every key this schema names, in declaration order.
  std::vector<std::string> keys() const;
  // Adds what `other` declares; a key declared by both is an internal error.
  void merge(const ConfigSchema& other);

 private:
  struct PluginSlot {
    std::string kind;
    bool required = false;
    std::string doc;
  };
  void claim(const std::string& key);
  std::vector<std::string> non_field_keys() const;  // sections, plugin blocks, free-form keys
  void run_checks(const ConfigNode& node, const Params& params) const;

  std::string doc_;
  std::vector<std::string> order_;
  std::vector<ParamSpec> fields_;
  std::map<std::string, FieldCheck> checks_;  // field name -> its check, for fields with one
  std::map<std::string, ConfigSchema> sections_;
  std::map<std::string, PluginSlot> plugins_;
  std::map<std::string, std::string> free_form_;
};

// The schema of a whole experiment config (what `efflow train` reads): core units add their
// top-level sections at start-up with EFFLOW_CONFIG_SECTION, so the config layer does not
// depend on them.
EFFLOW_EXPORT ConfigSchema& experiment_schema();

struct EFFLOW_EXPORT ConfigSectionRegistrar {
  // Adds `schema` as section `key` of experiment_schema(); an empty key merges it into the top.
  ConfigSectionRegistrar(const std::string& key, ConfigSchema (*make)());
};

}  // namespace efflow

// EFFLOW_CONFIG_SECTION("train", train_schema) where `ConfigSchema train_schema()` builds it.
#define EFFLOW_CONFIG_SECTION(key, make_schema)                                          \
  static ::efflow::ConfigSectionRegistrar efflow_config_section_registrar_##make_schema( \
      key, make_schema)
