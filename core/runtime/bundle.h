// Policy bundles: one file that holds everything a trained policy needs to act, and nothing
// about the dataset it was trained on. `efflow export RUN_DIR --out FILE` writes one; the
// runtime (decision_runtime.h, c_api.h) acts from one; `efflow eval` builds one in memory from
// the run directory, so that every evaluation goes through the same loader.
//
// The file (little-endian):
//   "EFFLOWPB"                       8 bytes, the magic
//   u32 format version, u32 0        (kBundleFormatVersion; a newer one is refused)
//   u64 n, then n bytes of JSON      the header: component blocks, prediction, shapes,
//                                    observation features, decision settings, action
//                                    conversion, config hash, and the tensor table
//                                    (name, dtype, shape, offset into the data)
//   u64 m, then m bytes              the tensors' data, each at its offset
//   u64 FNV-1a 64 of every byte before it
// Not HDF5: the runtime must not need the dataset library (and HDF5 1.10 can crash on a
// damaged file), and a flat file is read with one bounded pass that a fuzzer can cover.
//
// Depends on: policy, base (ConfigNode: the blocks are JSON in the file), registry (the
// components are plugins, created by name). Not on config/ (yaml-cpp), data/ (HDF5) or sim/:
// libefflow_runtime links only the layers up to policy (core/CMakeLists.txt).
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "efflow/base/config_node.h"
#include "efflow/policy/policy.h"
#include "efflow/registry/registry.h"
#include "efflow/runtime/decision_runtime.h"

namespace efflow {

inline constexpr uint32_t kBundleFormatVersion = 1;

struct PolicyBundle {
  uint32_t format_version = kBundleFormatVersion;
  std::string efflow_version;  // of the efflow that wrote it
  std::string config_hash;     // of the run's resolved config (train/trainer.h config_hash)
  std::string source;          // where it came from, e.g. "runs/x checkpoints/final.h5 (ema)"
  // The plugin blocks ({type: ..., parameters}) of the components, as in the run's config.
  ConfigNode encoder, velocity_field, objective, sampler;
  FieldPrediction prediction;
  // As the policy was built for (its Policy completes the objective's part again).
  PolicyShapes shapes;
  DecisionSpec decision;
  // The network's state: "params/<name>" and "buffers/<name>" (normalisers are buffers), in
  // the network's order.
  std::vector<std::pair<std::string, Tensor>> tensors;
};

// The policy's components from its plugin blocks: one path for training (experiment.cc) and
// bundles. `policy_block` holds encoder, velocity_field, objective and optionally sampler (the
// objective's default sampler when absent).
EFFLOW_EXPORT PolicyComponents create_policy_components(const ConfigNode& policy_block,
                                                        FieldPrediction prediction,
                                                        const Registry& registry);

// A bundle of `policy` as it is now (its network's state is copied). The sampler block is
// `policy_block`'s, or the objective's default.
EFFLOW_EXPORT PolicyBundle make_policy_bundle(const Policy& policy, const ConfigNode& policy_block,
                                              DecisionSpec decision, std::string config_hash,
                                              std::string source);

// The file's bytes, and back. parse: UserError "<name>: ..." for anything that is not a whole,
// intact bundle of a format this efflow reads (bad magic, newer version, truncated, checksum,
// header that does not describe the data); it never reads outside `bytes`.
EFFLOW_EXPORT std::string serialize_policy_bundle(const PolicyBundle& bundle);
EFFLOW_EXPORT PolicyBundle parse_policy_bundle(std::span<const uint8_t> bytes,
                                               const std::string& name);
// Reads a file (UserError naming it when it cannot be read).
EFFLOW_EXPORT PolicyBundle read_policy_bundle(const std::string& path);

// A policy that acts: the Policy rebuilt from the bundle's blocks with its weights, and its
// decision settings.
struct LoadedPolicy {
  std::unique_ptr<Policy> policy;
  DecisionSpec decision;
  std::string source;
};
// UserError naming the component for a plugin that is not found or refuses its block, and the
// tensor for a state that does not fit the rebuilt network (a missing, extra, mis-shaped or
// non-finite tensor).
EFFLOW_EXPORT LoadedPolicy load_policy_bundle(const PolicyBundle& bundle, const Registry& registry);

}  // namespace efflow
