#include "efflow/data/sequence_dataset.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <utility>

#include "efflow/base/error.h"

namespace efflow::data {

std::vector<int64_t> window_starts(int64_t length, const SequenceOptions& options) {
  std::vector<int64_t> starts;
  for (int64_t s = -options.pad_before; s <= length - options.horizon + options.pad_after; ++s)
    starts.push_back(s);
  return starts;
}

SequenceDataset::SequenceDataset(const RobomimicReader& file, std::vector<std::string> keys,
                                 SequenceOptions options)
    : options_(std::move(options)), keys_(std::move(keys)) {
  if (options_.horizon < 1 || options_.pad_before < 0 || options_.pad_after < 0)
    throw UserError("sequence windows: horizon must be >= 1 and padding >= 0 (got horizon " +
                    std::to_string(options_.horizon) + ", pad_before " +
                    std::to_string(options_.pad_before) + ", pad_after " +
                    std::to_string(options_.pad_after) + ")");
  if (keys_.empty()) throw UserError("sequence windows of '" + file.path() + "': no keys given");
  demos_ = options_.mask.empty() ? file.demo_names() : file.mask(options_.mask);
  if (demos_.empty())
    throw UserError("'" + file.path() + "': no demos in mask '" + options_.mask + "'");
  if (options_.max_demos > 0 && static_cast<int64_t>(demos_.size()) > options_.max_demos)
    demos_.resize(static_cast<size_t>(options_.max_demos));
  for (const std::string& key : keys_) {
    Column c;
    c.key = key;
    columns_.push_back(std::move(c));
  }
  int64_t rows = 0;
  for (size_t d = 0; d < demos_.size(); ++d) {
    int64_t length = -1;
    for (Column& c : columns_) {
      const Array a = file.read(demos_[d], c.key);  // UserError names a missing dataset
      const Shape step(a.shape.begin() + std::min<size_t>(1, a.shape.size()), a.shape.end());
      if (d == 0) {
        c.step_shape = step;
        c.row_size = a.row_size();
        c.bytes = !a.bytes.empty();
      } else if (step != c.step_shape) {
        throw UserError("'" + file.path() + "': data/" + demos_[d] + "/" + c.key +
                        " has rows of a different shape than in " + demos_[0]);
      }
      if (length >= 0 && a.rows() != length)
        throw UserError("'" + file.path() + "': data/" + demos_[d] + "/" + c.key + " has " +
                        std::to_string(a.rows()) + " rows, the demo's other keys " +
                        std::to_string(length));
      length = a.rows();
      if (c.bytes) {
        c.raw.insert(c.raw.end(), a.bytes.begin(), a.bytes.end());
      } else {
        // The reader refuses NaN and inf; a finite double beyond float32's range would become
        // inf here, unseen until the loss is NaN.
        const auto big = std::find_if(a.values.begin(), a.values.end(), [](double v) {
          return std::abs(v) > std::numeric_limits<float>::max();
        });
        if (big != a.values.end()) {
          const int64_t i = big - a.values.begin(), row = std::max<int64_t>(1, c.row_size);
          std::ostringstream value;
          value << *big;
          throw UserError("'" + file.path() + "': data/" + demos_[d] + "/" + c.key + " holds " +
                          value.str() + " at step " + std::to_string(i / row) +
                          ", beyond float32's range");
        }
        c.values.insert(c.values.end(), a.values.begin(), a.values.end());
      }
    }
    demo_offset_.push_back(rows);
    demo_length_.push_back(length);
    rows += length;
    for (int64_t s : window_starts(length, options_)) windows_.emplace_back(static_cast<int>(d), s);
  }
  if (windows_.empty())
    throw UserError("'" + file.path() + "': no demo is long enough for a window of " +
                    std::to_string(options_.horizon) + " steps");
}

const SequenceDataset::Column& SequenceDataset::column(const std::string& key) const {
  for (const Column& c : columns_)
    if (c.key == key) return c;
  throw UserError("sequence dataset: no key '" + key + "' (loaded keys only)");
}

SequenceDataset::Column& SequenceDataset::column(const std::string& key) {
  return const_cast<Column&>(std::as_const(*this).column(key));
}

void SequenceDataset::convert_column(
    const std::string& key, const Shape& step_shape,
    const std::function<void(std::span<const float>, float*)>& convert) {
  Column& c = column(key);
  if (c.bytes) throw UserError("sequence dataset: '" + key + "' holds bytes (images)");
  const int64_t rows = static_cast<int64_t>(c.values.size()) / c.row_size;
  const int64_t new_size = shape_numel(step_shape);
  std::vector<float> converted(static_cast<size_t>(rows * new_size));
  for (int64_t r = 0; r < rows; ++r) {
    convert({c.values.data() + r * c.row_size, static_cast<size_t>(c.row_size)},
            converted.data() + r * new_size);
  }
  c.values = std::move(converted);
  c.step_shape = step_shape;
  c.row_size = new_size;
}

const Shape& SequenceDataset::step_shape(const std::string& key) const {
  return column(key).step_shape;
}

std::pair<int, int64_t> SequenceDataset::window(int64_t i) const {
  EFFLOW_CHECK(i >= 0 && i < size()) << "window " << i << " of " << size();
  return windows_[i];
}

int64_t SequenceDataset::row_of(int64_t window_index, int64_t j) const {
  const auto [demo, start] = window(window_index);
  // Steps before the demo repeat its first step, steps after it its last.
  const int64_t step = std::clamp<int64_t>(start + j, 0, demo_length_[demo] - 1);
  return demo_offset_[demo] + step;
}

TensorDict SequenceDataset::batch(std::span<const int64_t> indices) const {
  const int64_t b = static_cast<int64_t>(indices.size()), h = options_.horizon;
  TensorDict out;
  for (const Column& c : columns_) {
    if (c.bytes) continue;
    Shape shape{b, h};
    shape.insert(shape.end(), c.step_shape.begin(), c.step_shape.end());
    Tensor t = Tensor::empty(shape);
    float* dst = t.data<float>();
    for (int64_t k = 0; k < b; ++k) {
      for (int64_t j = 0; j < h; ++j) {
        std::copy_n(c.values.data() + row_of(indices[k], j) * c.row_size, c.row_size,
                    dst + (k * h + j) * c.row_size);
      }
    }
    out.emplace(c.key, std::move(t));
  }
  return out;
}

void rotated_image_patch_chw(const uint8_t* hwc, const Shape& shape, double angle_rad, int64_t top,
                             int64_t left, int64_t size, float* out) {
  EFFLOW_CHECK(shape.size() == 3 && top >= 0 && left >= 0 && top + size <= shape[0] &&
               left + size <= shape[1])
      << "rotated_image_patch_chw: patch " << size << " at (" << top << ", " << left
      << ") of an image " << shape_string(shape);
  const int64_t height = shape[0], width = shape[1], channels = shape[2];
  const double c = std::cos(angle_rad), s = std::sin(angle_rad);
  const double cx = 0.5 * static_cast<double>(width - 1),
               cy = 0.5 * static_cast<double>(height - 1);
  auto byte = [&](int64_t row, int64_t col, int64_t ch) -> double {
    if (row < 0 || row >= height || col < 0 || col >= width) return 0.0;
    return hwc[(row * width + col) * channels + ch];
  };
  for (int64_t y = 0; y < size; ++y) {
    for (int64_t x = 0; x < size; ++x) {
      // The plane point of this pixel (x right, y up), turned back by the angle.
      const double px = static_cast<double>(left + x) - cx, py = cy - static_cast<double>(top + y);
      const double sx = c * px + s * py, sy = -s * px + c * py;
      const double col = sx + cx, row = cy - sy;
      const int64_t c0 = static_cast<int64_t>(std::floor(col)),
                    r0 = static_cast<int64_t>(std::floor(row));
      const double fc = col - static_cast<double>(c0), fr = row - static_cast<double>(r0);
      for (int64_t ch = 0; ch < channels; ++ch) {
        const double v = (1 - fr) * ((1 - fc) * byte(r0, c0, ch) + fc * byte(r0, c0 + 1, ch)) +
                         fr * ((1 - fc) * byte(r0 + 1, c0, ch) + fc * byte(r0 + 1, c0 + 1, ch));
        out[(ch * size + y) * size + x] = static_cast<float>(v * (1.0 / 255.0));
      }
    }
  }
}

Tensor SequenceDataset::image_batch(const std::string& key, std::span<const int64_t> indices,
                                    int64_t steps, int64_t crop, Rng* rng,
                                    std::span<const double> angles) const {
  const Column& c = column(key);
  if (!c.bytes || c.step_shape.size() != 3) {
    throw UserError("sequence dataset: '" + key + "' is not an image (rows of shape " +
                    shape_string(c.step_shape) + ", expected [H, W, C] bytes)");
  }
  const int64_t height = c.step_shape[0], width = c.step_shape[1], channels = c.step_shape[2];
  if (crop < 1 || crop > std::min(height, width)) {
    throw UserError("'" + key + "': a crop of " + std::to_string(crop) + " pixels does not fit " +
                    "its images of " + std::to_string(height) + "x" + std::to_string(width));
  }
  EFFLOW_CHECK(steps >= 1 && steps <= options_.horizon) << "image_batch: " << steps << " steps";
  const int64_t b = static_cast<int64_t>(indices.size());
  EFFLOW_CHECK(angles.empty() || static_cast<int64_t>(angles.size()) == b)
      << "image_batch: " << angles.size() << " angles for " << b << " windows";
  Tensor t = Tensor::empty({b, steps, channels, crop, crop});
  float* dst = t.data<float>();
  const int64_t patch = channels * crop * crop;
  for (int64_t k = 0; k < b; ++k) {
    for (int64_t j = 0; j < steps; ++j) {
      int64_t top = (height - crop) / 2, left = (width - crop) / 2;
      if (rng) {
        top = rng->uniform_int(0, height - crop + 1);
        left = rng->uniform_int(0, width - crop + 1);
      }
      const uint8_t* image = c.raw.data() + row_of(indices[k], j) * c.row_size;
      float* to = dst + (k * steps + j) * patch;
      if (angles.empty()) {
        image_patch_chw(image, c.step_shape, top, left, crop, to);
      } else {
        rotated_image_patch_chw(image, c.step_shape, angles[k], top, left, crop, to);
      }
    }
  }
  return t;
}

}  // namespace efflow::data
