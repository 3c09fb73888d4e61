// Datasets in robomimic's HDF5 layout, readable by h5py and robomimic:
//   data                 attrs total (int64), env_args (JSON string)
//   data/demo_<i>        attr num_samples; datasets actions [T, A], rewards [T], dones [T],
//                        states [T, S]; groups obs/ and next_obs/ with one dataset per key
//                        ([T, ...], float32, or uint8 for images)
//   mask/train, mask/valid  demo names (fixed-length byte strings)
//
// Depends on: efflow/sim/task.h (ObservationDict), HDF5 C++ API (in robomimic.cc only).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "efflow/sim/task.h"
#include "efflow_export.h"

namespace efflow::data {

// One demonstration, step by step (obs[t] is seen before actions[t], next_obs[t] after it).
struct Demo {
  std::vector<std::vector<double>> actions;
  std::vector<double> rewards;
  std::vector<int64_t> dones;
  std::vector<std::vector<double>> states;
  std::vector<ObservationDict> obs;
  std::vector<ObservationDict> next_obs;
  uint64_t episode_seed = 0;  // stored as demo attr "episode_seed"
  int size() const { return static_cast<int>(actions.size()); }
};

// A dense row-major array read from a dataset.
struct Array {
  std::vector<int64_t> shape;
  std::vector<double> values;  // numeric data converted to double
  std::vector<uint8_t> bytes;  // uint8 data (images) stays as bytes
  int64_t rows() const { return shape.empty() ? 0 : shape[0]; }
  int64_t row_size() const;
};

class EFFLOW_EXPORT RobomimicWriter {
 public:
  // Creates (truncates) `path`; UserError naming it when it cannot be created.
  RobomimicWriter(const std::string& path, const std::string& env_args_json);
  ~RobomimicWriter();
  void add_demo(const Demo& demo);  // written at once, named demo_<count>
  // Writes data attrs and mask/train, mask/valid (`valid_fraction` of the demos, at least
  // one when there are two or more, chosen evenly) and closes the file.
  void finish(double valid_fraction = 0.1);
  int demo_count() const { return count_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int count_ = 0;
  int64_t total_ = 0;
};

class EFFLOW_EXPORT RobomimicReader {
 public:
  // Opens and checks the layout; UserError naming the file and the missing group, dataset or
  // attribute when it is not a robomimic dataset.
  explicit RobomimicReader(const std::string& path);
  ~RobomimicReader();

  const std::string& path() const { return path_; }
  std::string env_args_json() const;
  int64_t total() const;
  std::vector<std::string> demo_names() const;  // demo_0, demo_1, ... in index order
  std::vector<std::string> mask(const std::string& name) const;  // "train" / "valid"
  int64_t num_samples(const std::string& demo) const;
  // A dataset under data/<demo>/, e.g. "actions", "states", "obs/robot0_eef_pos".
  Array read(const std::string& demo, const std::string& dataset) const;
  std::vector<std::string> obs_keys(const std::string& demo) const;
  bool has(const std::string& demo, const std::string& dataset) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string path_;
};

}  // namespace efflow::data
