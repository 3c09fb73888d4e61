#include "efflow/policy/observation.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "efflow/base/error.h"
#include "efflow/policy/pose.h"

namespace efflow {

const char* symmetry_name(ObservationSymmetry s) {
  switch (s) {
    case ObservationSymmetry::kPosition:
      return "position";
    case ObservationSymmetry::kQuaternion:
      return "quaternion";
    case ObservationSymmetry::kPlanarPoints:
      return "planar points";
    case ObservationSymmetry::kInvariant:
      return "invariant";
    case ObservationSymmetry::kNotEquivariant:
      return "not equivariant";
  }
  return "?";
}

ObservationFeature observation_feature(const std::string& key, ObservationSymmetry symmetry,
                                       const Shape& raw_shape) {
  ObservationFeature f;
  f.key = key;
  f.symmetry = symmetry;
  f.raw_shape = raw_shape;
  const int64_t n = shape_numel(raw_shape);
  auto expect = [&](bool ok, const std::string& what) {
    if (!ok) {
      throw UserError("observation '" + key + "' (" + symmetry_name(symmetry) + "): expected " +
                      what + ", got shape " + shape_string(raw_shape));
    }
  };
  switch (symmetry) {
    case ObservationSymmetry::kPosition:
      expect(raw_shape == Shape{3}, "[3]");
      f.feature_shape = {3};
      f.layout = PlanarLayout{{{0, 1}}, {2}};
      f.plan.symmetric_pairs = {{0, 1}};
      f.plan.min_max = {2};
      break;
    case ObservationSymmetry::kQuaternion:
      expect(raw_shape == Shape{4}, "[4] (x, y, z, w)");
      f.feature_shape = {kRotation6dDim};
      // Rows (R00 R01 R02), (R10 R11 R12): the column pairs (R0j, R1j) turn; unchanged by the
      // normaliser, as the reference leaves rotations.
      f.layout = PlanarLayout{{{0, 3}, {1, 4}, {2, 5}}, {}};
      break;
    case ObservationSymmetry::kPlanarPoints:
      expect(raw_shape.size() == 2 && raw_shape[1] == 2, "[N, 2]");
      f.feature_shape = raw_shape;
      f.layout = PlanarLayout::planar_sequence(raw_shape[0]);
      f.plan = NormalizationPlan::from_layout(f.layout);
      break;
    case ObservationSymmetry::kInvariant:
    case ObservationSymmetry::kNotEquivariant:
      f.feature_shape = raw_shape;
      for (int64_t i = 0; i < n; ++i) f.plan.min_max.push_back(i);
      if (symmetry == ObservationSymmetry::kInvariant) {
        for (int64_t i = 0; i < n; ++i) f.layout.scalars.push_back(i);
      }
      break;
  }
  return f;
}

void convert_image_observation(const ObservationFeature& f, std::span<const uint8_t> raw,
                               float* out) {
  EFFLOW_CHECK(f.image && static_cast<int64_t>(raw.size()) == f.raw_size())
      << "convert_image_observation: " << f.key << " has " << raw.size() << " bytes";
  const int64_t crop = f.feature_shape[1];
  image_patch_chw(raw.data(), f.raw_shape, (f.raw_shape[0] - crop) / 2, (f.raw_shape[1] - crop) / 2,
                  crop, out);
}

void convert_observation(const ObservationFeature& f, std::span<const float> raw, float* out) {
  EFFLOW_CHECK(static_cast<int64_t>(raw.size()) == f.raw_size())
      << "convert_observation: " << f.key << " has " << raw.size() << " values";
  if (f.symmetry == ObservationSymmetry::kQuaternion) {
    const double q[4] = {raw[0], raw[1], raw[2], raw[3]};
    const std::array<double, 6> rows = rotation6d_from_quat_xyzw(q);
    for (int i = 0; i < kRotation6dDim; ++i) out[i] = static_cast<float>(rows[i]);
    return;
  }
  std::copy(raw.begin(), raw.end(), out);
}

void image_patch_chw(const uint8_t* hwc, const Shape& shape, int64_t top, int64_t left,
                     int64_t size, float* out) {
  EFFLOW_CHECK(shape.size() == 3 && top >= 0 && left >= 0 && top + size <= shape[0] &&
               left + size <= shape[1])
      << "image_patch_chw: patch " << size << " at (" << top << ", " << left << ") of an image "
      << shape_string(shape);
  const int64_t width = shape[1], channels = shape[2];
  for (int64_t ch = 0; ch < channels; ++ch) {
    float* plane = out + ch * size * size;
    for (int64_t y = 0; y < size; ++y) {
      const uint8_t* from = hwc + ((top + y) * width + left) * channels + ch;
      float* to = plane + y * size;
      for (int64_t x = 0; x < size; ++x) to[x] = from[x * channels] * (1.0f / 255.0f);
    }
  }
}

void check_observation(const ObservationDict& observation,
                       const std::vector<ObservationFeature>& features, bool finite) {
  for (const ObservationFeature& f : features) {
    auto it = observation.find(f.key);
    if (it == observation.end()) {
      throw UserError("observation '" + f.key + "': missing (the policy was trained on it)");
    }
    const ObservationArray& raw = it->second;
    const int64_t values = static_cast<int64_t>(f.image ? raw.u8.size() : raw.f32.size());
    if (raw.shape != f.raw_shape || values != f.raw_size()) {
      throw UserError("observation '" + f.key + "': " + shape_string(raw.shape) + " of " +
                      std::to_string(values) + (f.image ? " bytes" : " floats") +
                      ", the policy was trained on " + shape_string(f.raw_shape) +
                      (f.image ? " (task.image_size?)" : ""));
    }
    if (finite) {
      for (float v : raw.f32) {
        if (!std::isfinite(v)) throw UserError("observation '" + f.key + "': a non-finite value");
      }
    }
  }
}

TensorDict observation_history(std::span<const ObservationDict* const> history,
                               const std::vector<ObservationFeature>& features, int64_t to) {
  TensorDict out;
  observation_history(history, features, to, out);
  return out;
}

void observation_history(std::span<const ObservationDict* const> history,
                         const std::vector<ObservationFeature>& features, int64_t to,
                         TensorDict& out) {
  EFFLOW_CHECK(!history.empty()) << "observation_history: no observations";
  for (const ObservationDict* obs : history) check_observation(*obs, features, false);
  std::erase_if(out, [&](const auto& entry) {
    return std::none_of(features.begin(), features.end(),
                        [&](const ObservationFeature& f) { return f.key == entry.first; });
  });
  for (const ObservationFeature& f : features) {
    Shape shape = {1, to};
    shape.insert(shape.end(), f.feature_shape.begin(), f.feature_shape.end());
    Tensor t = Tensor::empty(shape);
    float* dst = t.data<float>();
    for (int64_t j = 0; j < to; ++j) {
      const size_t from_end = static_cast<size_t>(to - 1 - j);
      const ObservationDict& obs =
          *history[history.size() - 1 - std::min(from_end, history.size() - 1)];
      const ObservationArray& raw = obs.at(f.key);
      if (f.image) {
        convert_image_observation(f, raw.u8, dst + j * f.feature_size());
      } else {
        convert_observation(f, raw.f32, dst + j * f.feature_size());
      }
    }
    out[f.key] = std::move(t);  // finds the key when `out` holds it: no copy
  }
}

}  // namespace efflow
