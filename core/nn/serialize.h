// Checkpoints: modules and optimiser state in HDF5 files that h5py reads directly.
//
// An Archive is an in-memory set of tensors keyed by slash-separated paths plus scalar
// attributes, saved to and loaded from one HDF5 file. A module's tensors go under
// "<group>/params/<dotted name>" and "<group>/buffers/<dotted name>" (one dataset each, named
// with the PyTorch state_dict name), so save_module() writes "/params/final_conv.1.weight".
// AdamW state goes under "<group>/exp_avg/<name>", ".../exp_avg_sq/<name>", ".../step/<name>";
// an EMA under "<group>/params/..." with its step count as an attribute.
// Saving writes a temporary file in the target's folder and renames it over the target, so a
// crash never leaves a half-written checkpoint. Each dataset carries the FNV-1a of its values
// (attribute efflow_fnv1a64), checked on load: a damaged value is a UserError naming it. Loading a
// module is strict: a missing, extra or mis-shaped tensor is a UserError naming it (and both
// shapes), and nothing is changed.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <variant>
#include <vector>

#include "efflow/nn/module.h"

namespace efflow::nn {

class AdamW;
class EmaModel;

class EFFLOW_EXPORT Archive {
 public:
  using Attribute = std::variant<int64_t, double, std::string>;

  // path: "a/b/name"; the last component is the dataset name (dots allowed), the others are
  // groups. Stores the handle: the data is read when saving.
  void put(const std::string& path, const Tensor& tensor);
  bool contains(const std::string& path) const;
  // Throws UserError naming the file and path when absent.
  const Tensor& get(const std::string& path) const;
  // Names of the datasets directly inside `group` ("" is the root), sorted.
  std::vector<std::string> names_in(const std::string& group) const;

  // key: "group/name" sets attribute `name` on group `group` ("name" alone: on the root).
  void set_attribute(const std::string& key, Attribute value);
  bool has_attribute(const std::string& key) const;
  // Removes the attribute (none there: nothing happens); files of older versions lack some.
  void erase_attribute(const std::string& key);
  // Throws UserError naming the file and key when absent or of another type.
  int64_t int_attribute(const std::string& key) const;
  double double_attribute(const std::string& key) const;  // ints convert
  std::string string_attribute(const std::string& key) const;

  // Atomic: temp file beside `file`, then rename. UserError naming the file on failure.
  void save(const std::string& file) const;
  // Reads every dataset (float32 / float64 stay so; integer datasets become float64) and
  // every scalar or string attribute. UserError naming the file when it cannot be read. The
  // file is read first in a child process (run_in_child_process), as datasets are: HDF5 1.10.8
  // can crash or loop on a damaged file, and such a file is then refused with one UserError.
  static Archive load(const std::string& file);
  // The file this archive was loaded from (for messages); "" when built in memory.
  const std::string& source() const { return source_; }

 private:
  static Archive load_in_this_process(const std::string& file);

  std::map<std::string, Tensor> tensors_;
  std::map<std::string, Attribute> attributes_;
  std::string source_;
};

// Module state under "<group>/params" and "<group>/buffers" ("" group: at the root).
EFFLOW_EXPORT void write_module(Archive& archive, const std::string& group, const Module& module);
// Strict: every parameter and buffer must be present with its shape and nothing else may be
// there; then copies the values in (converting the dtype if the file's differs).
EFFLOW_EXPORT void read_module(const Archive& archive, const std::string& group, Module& module);

EFFLOW_EXPORT void write_optimizer(Archive& archive, const std::string& group,
                                   const AdamW& optimizer);
// Strict like read_module, keyed by the optimiser's parameter names; restores lr too.
EFFLOW_EXPORT void read_optimizer(const Archive& archive, const std::string& group,
                                  AdamW& optimizer);

// The averaged model under "<group>/params", ... and its update count as the attribute
// "<group>/optimization_step", so that the decay schedule resumes where it stopped.
EFFLOW_EXPORT void write_ema(Archive& archive, const std::string& group, const EmaModel& ema);
EFFLOW_EXPORT void read_ema(const Archive& archive, const std::string& group, EmaModel& ema);

// One module per file, at the root ("/params/<name>", "/buffers/<name>").
EFFLOW_EXPORT void save_module(const Module& module, const std::string& file);
EFFLOW_EXPORT void load_module(Module& module, const std::string& file);

}  // namespace efflow::nn
