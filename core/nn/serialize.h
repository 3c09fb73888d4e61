// Checkpoints in memory: modules and optimiser state as an Archive, which data/checkpoint_file.h
// saves to and loads from one HDF5 file that h5py reads directly. The file form lives in the
// data layer, the one library that links HDF5, so that the engine (and the runtime of policy
// bundles, which fills an Archive from a bundle) does not.
//
// An Archive is an in-memory set of tensors keyed by slash-separated paths plus scalar
// attributes. A module's tensors go under
// "<group>/params/<dotted name>" and "<group>/buffers/<dotted name>" (one dataset each, named
// with the PyTorch state_dict name), so save_module() writes "/params/final_conv.1.weight".
// AdamW state goes under "<group>/exp_avg/<name>", ".../exp_avg_sq/<name>", ".../step/<name>";
// an EMA under "<group>/params/..." with its step count as an attribute.
// Reading a module is strict: a missing, extra or mis-shaped tensor is a UserError naming it (and
// both shapes), and nothing is changed.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "efflow/nn/module.h"

namespace efflow::nn {

class AdamW;
class EmaModel;

class EFFLOW_EXPORT Archive {
 public:
  using Attribute = std::variant<int64_t, double, std::string>;

  Archive() = default;
  // An archive read from `source` (a file, named in messages), as the file readers build one.
  Archive(std::string source, std::map<std::string, Tensor> tensors,
          std::map<std::string, Attribute> attributes)
      : tensors_(std::move(tensors)),
        attributes_(std::move(attributes)),
        source_(std::move(source)) {}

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

  // Everything, for the file writers: paths without a leading '/', attributes by "group/name".
  const std::map<std::string, Tensor>& tensors() const { return tensors_; }
  const std::map<std::string, Attribute>& attributes() const { return attributes_; }
  // The file this archive was loaded from (for messages); "" when built in memory.
  const std::string& source() const { return source_; }

 private:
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

}  // namespace efflow::nn
