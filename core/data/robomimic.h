// Datasets in robomimic's HDF5 layout, readable by h5py and robomimic:
//   data                 attrs total (int64), env_args (JSON string)
//   data/demo_<i>        attr num_samples; datasets actions [T, A], rewards [T], dones [T],
//                        states [T, S]; groups obs/ and next_obs/ with one dataset per key
//                        ([T, ...], float32, or uint8 for images)
//   mask/train, mask/valid  demo names (fixed-length byte strings)
// That is what RobomimicWriter writes; RobomimicReader needs less (see below).
//
// Depends on: policy/observation.h (ObservationDict), HDF5 C++ API (in robomimic.cc only).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "efflow/policy/observation.h"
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
struct EFFLOW_EXPORT Array {
  std::vector<int64_t> shape;
  std::vector<double> values;  // numeric data converted to double
  std::vector<uint8_t> bytes;  // uint8 data (images) stays as bytes
  int64_t rows() const { return shape.empty() ? 0 : shape[0]; }
  int64_t row_size() const;
};

class EFFLOW_EXPORT RobomimicWriter {
 public:
  // Builds the file in memory; finish() writes it to `path` whole (write_file_atomically: a
  // temporary beside it, renamed over it only when every write succeeded). Until then a file
  // already at `path` is untouched, and a writer destroyed before finish() (an error, Ctrl-C)
  // leaves nothing on disk. UserError naming `path` when its folder does not exist or it is a
  // folder; finish()'s UserError names it and the reason ("No space left on device").
  RobomimicWriter(const std::string& path, const std::string& env_args_json);
  ~RobomimicWriter();
  void add_demo(const Demo& demo);  // written at once, named demo_<count>
  // Writes data attrs and mask/train, mask/valid (`valid_fraction` of the demos, at least
  // one when there are two or more, chosen evenly), closes the file and moves it to `path`.
  void finish(double valid_fraction = 0.1);
  int demo_count() const { return count_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int count_ = 0;
  int64_t total_ = 0;
};

// Reads files written by robomimic and h5py as well as RobomimicWriter's. Only what is asked
// for must exist: data/ needs demo_<i> groups (or, with none, attribute env_args), and a
// dataset, mask or attribute is looked up when it is read. Numeric datasets of any integer or
// float type (robomimic stores float64) come back as double, uint8 as bytes, h5py's bool
// enums as 0/1; masks may be fixed-length ('S' arrays) or variable-length strings, ASCII or
// UTF-8. Numbers must be finite. Every failure is a one-line UserError naming the file and the
// HDF5 object (demo and key): a link that leads nowhere (a dangling soft link, an external
// link to a missing file), a group where a dataset belongs or the other way round, a NaN or
// inf (with its step), and any error HDF5 itself reports while reading.
//
// HDF5 1.10.8 itself does not survive every damaged file (a heap overflow, a segfault or an
// endless loop inside the library, found by tests/fuzz). So the constructor first makes, in a
// child process (run_in_child_process), every read this reader can be asked for; a file that
// takes the child down is refused with one UserError naming it, before this process touches
// it. The file is therefore read twice (the child's pass costs about as much as reading
// everything once).
class EFFLOW_EXPORT RobomimicReader {
 public:
  // Opens the file; UserError naming it when it cannot be opened or has no group 'data' with
  // demos (or attribute env_args), when a demo_<i> of data/ is not a group that opens, or when
  // reading it crashes the HDF5 library (or runs past a CPU limit of 2 s + 5 s per MiB).
  explicit RobomimicReader(const std::string& path);
  ~RobomimicReader();

  const std::string& path() const { return path_; }
  // Attribute data.env_args; UserError naming the file and attribute when it is missing.
  std::string env_args_json() const;
  // Attribute data.total, or the demos' num_samples summed when the file has no total.
  int64_t total() const;
  // demo_<i> groups of data/ by their number (demo_0, demo_2, demo_11): numbers may have gaps.
  std::vector<std::string> demo_names() const;
  // Demo names in mask/<name> ("train", "valid", or any other filter key), in stored order.
  std::vector<std::string> mask(const std::string& name) const;
  // Whether the file has a dataset mask/<name> (not whether it holds any names).
  bool has_mask(const std::string& name) const;
  // Attribute num_samples, or the number of rows of actions when the demo has no such attribute.
  int64_t num_samples(const std::string& demo) const;
  // A dataset under data/<demo>/, e.g. "actions", "states", "obs/robot0_eef_pos"; UserError
  // "'<file>': data/<demo> has no dataset '<key>' (it has: ...)" when it is not there, and
  // "'<file>': dataset 'data/<demo>/<key>' holds a non-finite value (nan) at step <t> ..." for
  // a NaN or inf.
  Array read(const std::string& demo, const std::string& dataset) const;
  std::vector<std::string> obs_keys(const std::string& demo) const;  // datasets under obs/
  // Whether there is a dataset there (false for a group); UserError for a broken link.
  bool has(const std::string& demo, const std::string& dataset) const;

 private:
  struct Unchecked {};
  RobomimicReader(const std::string& path, Unchecked);  // opens without the child's pass
  void open();
  // Every read a caller can make of this file, each allowed to fail with a UserError: the
  // child's pass of the public constructor.
  void read_everything() const;

  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string path_;
};

}  // namespace efflow::data
