// Training windows over a robomimic dataset, cut the way Diffusion Policy's SequenceSampler
// cuts them. A window is `horizon` consecutive steps of one demo; it may start up to
// `pad_before` steps before the demo's first step and end up to `pad_after` steps after its
// last, and the steps outside the demo repeat its first or last step. With an observation
// history of To steps and Ta executed actions, Diffusion Policy uses pad_before = To - 1 (the
// first window's history is the first step repeated) and pad_after = Ta - 1 (the last
// windows' predictions run past the end, repeating the final action).
//
// Depends on: robomimic.h, efflow/tensor (batches are float32 tensors; uint8 images are kept
// as bytes, and cropped and scaled to [0, 1] when a batch is made).
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "efflow/data/robomimic.h"
#include "efflow/policy/observation.h"
#include "efflow/policy/shapes.h"
#include "efflow/tensor/tensor.h"
#include "efflow_export.h"

namespace efflow::data {

struct SequenceOptions {
  int horizon = 16;
  int pad_before = 1;  // To - 1
  int pad_after = 7;   // Ta - 1
  // Which demos: "train" or "valid" (the file's masks), or "" for all of them.
  std::string mask = "train";
  // Only the first max_demos demos of the mask (in the mask's order); 0 = all.
  int64_t max_demos = 0;
};

// Window `start` offsets of a demo of `length` steps: -pad_before .. length - horizon +
// pad_after (none when that range is empty).
EFFLOW_EXPORT std::vector<int64_t> window_starts(int64_t length, const SequenceOptions& options);

// image_patch_chw (policy/observation.h) cuts the straight patch.
using efflow::image_patch_chw;
// The same patch of the image turned by `angle_rad` about its centre: out(p) = in(R^-1 p),
// bilinear, zeros where the source falls outside.
EFFLOW_EXPORT void rotated_image_patch_chw(const uint8_t* hwc, const Shape& shape, double angle_rad,
                                           int64_t top, int64_t left, int64_t size, float* out);

class EFFLOW_EXPORT SequenceDataset {
 public:
  // Loads `keys`, datasets under data/<demo>/ such as "actions" or "obs/robot0_eef_pos", of
  // the demos in options.mask. UserError naming the file, demo and dataset when one is missing
  // or the rows of a key differ in shape between demos; or when no window fits.
  SequenceDataset(const RobomimicReader& file, std::vector<std::string> keys,
                  SequenceOptions options);

  int64_t size() const { return static_cast<int64_t>(windows_.size()); }
  const std::vector<std::string>& demos() const { return demos_; }
  const std::vector<std::string>& keys() const { return keys_; }
  const SequenceOptions& options() const { return options_; }
  // The shape of one step of `key` (e.g. {3} for a position, {84, 84, 3} for an image).
  const Shape& step_shape(const std::string& key) const;
  // Which demo window `i` comes from and the demo step of its first row (may be negative).
  std::pair<int, int64_t> window(int64_t i) const;

  // Rewrites every row of the float column `key` once, in place: convert(row in, row out),
  // rows of `step_shape` afterwards (e.g. 7-D task actions -> 10-D poses), so that batches
  // need no per-step conversion. UserError for an unknown or byte (image) key.
  void convert_column(const std::string& key, const Shape& step_shape,
                      const std::function<void(std::span<const float>, float*)>& convert);

  // Windows `indices` of every float column stacked: key -> [B, horizon, step shape...],
  // float32. Byte columns (images) come from image_batch(), which copies only what is used.
  TensorDict batch(std::span<const int64_t> indices) const;

  // The byte column `key` (rows [H, W, C], an image) of windows `indices`: the first `steps`
  // steps of each window, each cut to a `crop` x `crop` patch, channel first and scaled to
  // [0, 1]: [B, steps, C, crop, crop]. The patch is centred, or, when `rng` is given, at an
  // offset drawn for each window and step (Diffusion Policy's random crop). One pass over the
  // bytes of the patches: the dataset stays uint8 in memory. With `angles` (one per window),
  // each window's images are first turned by its angle about their centre (bilinear, zeros
  // outside; image_rotation.h's convention: counter-clockwise with rows running down), then
  // cut. UserError for a float key or a crop larger than the image.
  Tensor image_batch(const std::string& key, std::span<const int64_t> indices, int64_t steps,
                     int64_t crop, Rng* rng, std::span<const double> angles = {}) const;

 private:
  struct Column {
    std::string key;
    Shape step_shape;
    int64_t row_size = 0;
    bool bytes = false;         // uint8 data (images), scaled by 1/255 in batches
    std::vector<float> values;  // all demos' rows, concatenated
    std::vector<uint8_t> raw;
  };
  const Column& column(const std::string& key) const;
  // The row of the loaded columns that step j of window `window_index` reads.
  int64_t row_of(int64_t window_index, int64_t j) const;
  Column& column(const std::string& key);

  SequenceOptions options_;
  std::vector<std::string> keys_, demos_;
  std::vector<int64_t> demo_offset_, demo_length_;  // first row and length of each demo
  std::vector<Column> columns_;
  std::vector<std::pair<int, int64_t>> windows_;  // (demo, start)
};

}  // namespace efflow::data
