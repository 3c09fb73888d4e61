// The plugin ABI: the one C entry point every plugin library exports, and the plain
// descriptor it returns. The loader checks abi_version and the struct sizes before touching
// anything else, so an old or foreign library is refused with a message naming its file.
//
// ABI versions: 1 the first; 2 ParamSpec gained its ParamDomain (ranges and choices) and the
// descriptor param_spec_struct_size; 3 Objective::loss takes the TrainingProgress, and Objective
// gained supports_clean_action_prediction() and check_run_length(); 4 Task gained image_size()
// (a new virtual: a task plugin built before would be called through the wrong slots); 5 Shape
// (every tensor's sizes, and ObservationArray's) allocates from the block pool, a different type
// from std::vector<int64_t> (core/tensor/block_pool.h).
//
// A plugin library registers its components in one file, e.g.
//   EFFLOW_PLUGIN_LIBRARY("cfm", "0.1.0",
//       efflow::plugin_entry<efflow::Objective>("cfm", "plain conditional flow matching",
//                                                cfm_params(), make_cfm));
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "efflow/base/params.h"

extern "C" {

#define EFFLOW_PLUGIN_ABI_VERSION 6u  // 6: Task::goal_errors
#define EFFLOW_PLUGIN_ENTRY_SYMBOL "efflow_plugin_descriptor"

struct EfflowPluginEntry;  // C++ payload, see below; opaque to the C part

struct EfflowPluginDescriptor {
  uint32_t abi_version;  // EFFLOW_PLUGIN_ABI_VERSION at build time
  uint32_t struct_size;  // sizeof(EfflowPluginDescriptor) at build time
  const char* library_name;
  const char* library_version;
  const EfflowPluginEntry* entries;
  size_t entry_count;
  // sizeof(EfflowPluginEntry) at build time: the entries are C++ objects (std::string,
  // std::function), so a library built against another standard-library ABI is refused too.
  uint32_t entry_struct_size;
  // sizeof(efflow::ParamSpec) at build time: the entries hold their specs in a std::vector, so
  // entry_struct_size does not change when ParamSpec does; this catches a layout change that
  // came without a new ABI version.
  uint32_t param_spec_struct_size;
};

typedef const EfflowPluginDescriptor* (*EfflowPluginEntryPoint)(void);
}

// One component of a plugin library: its kind ("objective", "sampler", "velocity_field",
// "encoder", "task"), its name, its declared parameters and a type-erased factory that the
// registry casts back through the kind.
struct EfflowPluginEntry {
  std::string kind;
  std::string name;
  std::string summary;
  std::vector<efflow::ParamSpec> params;
  std::function<std::shared_ptr<void>(const efflow::Params&)> create;
};

namespace efflow {

// Each interface names its kind: `static constexpr const char* kKind = "objective";`.
template <class Interface, class Make>
EfflowPluginEntry plugin_entry(std::string name, std::string summary, std::vector<ParamSpec> params,
                               Make make) {
  return EfflowPluginEntry{Interface::kKind, std::move(name), std::move(summary), std::move(params),
                           [make](const Params& p) -> std::shared_ptr<void> {
                             return std::shared_ptr<Interface>(make(p));
                           }};
}

}  // namespace efflow

// Defines the entry point of a plugin library. The entries are built on first call and live
// as long as the library is loaded.
#define EFFLOW_PLUGIN_LIBRARY(library_name, library_version, ...)                     \
  extern "C" __attribute__((visibility("default"))) const EfflowPluginDescriptor*     \
  efflow_plugin_descriptor(void) {                                                    \
    static const std::vector<EfflowPluginEntry> entries = {__VA_ARGS__};              \
    static const EfflowPluginDescriptor descriptor = {EFFLOW_PLUGIN_ABI_VERSION,      \
                                                      sizeof(EfflowPluginDescriptor), \
                                                      library_name,                   \
                                                      library_version,                \
                                                      entries.data(),                 \
                                                      entries.size(),                 \
                                                      sizeof(EfflowPluginEntry),      \
                                                      sizeof(efflow::ParamSpec)};     \
    return &descriptor;                                                               \
  }
