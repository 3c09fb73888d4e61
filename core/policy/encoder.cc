#include "efflow/policy/encoder.h"

#include "efflow/equi/action_layout.h"
#include "efflow/tensor/ops.h"

namespace efflow {

std::vector<std::string> select_observation_keys(const PolicyShapes& shapes,
                                                 const std::vector<std::string>& requested,
                                                 bool images, const std::string& param) {
  std::vector<std::string> available;
  std::string names;
  for (const auto& [key, spec] : shapes.observations) {
    if (spec.is_image != images) continue;
    available.push_back(key);
    names += (names.empty() ? "" : ", ") + key;
  }
  if (requested.empty()) return available;
  for (const std::string& key : requested) {
    auto it = shapes.observations.find(key);
    if (it == shapes.observations.end() || it->second.is_image != images) {
      throw UserError(
          param + ": '" + key + "' is not " + (images ? "an image" : "a low-dim") +
          " observation of this task (available: " + (names.empty() ? "(none)" : names) + ")");
    }
  }
  return requested;
}

Tensor gather_observation_steps(const TensorDict& observations,
                                const std::vector<std::string>& keys,
                                const std::vector<Shape>& key_shapes, int64_t obs_horizon,
                                const std::string& encoder) {
  EFFLOW_CHECK(!keys.empty() && keys.size() == key_shapes.size()) << encoder << ": keys/shapes";
  std::vector<Tensor, PoolAllocator<Tensor>> parts;  // no malloc per call
  parts.reserve(keys.size());
  int64_t batch = -1;
  for (size_t i = 0; i < keys.size(); ++i) {
    auto it = observations.find(keys[i]);
    if (it == observations.end()) {
      throw UserError(encoder + ": observation '" + keys[i] + "' is missing from the batch");
    }
    const Tensor& x = it->second;
    Shape expected = {batch < 0 ? x.size(0) : batch, obs_horizon};
    expected.insert(expected.end(), key_shapes[i].begin(), key_shapes[i].end());
    if (x.shape() != expected) {
      throw UserError(encoder + ": observation '" + keys[i] + "' must be " +
                      shape_string(expected) + " ([B, To, ...]), got " + shape_string(x.shape()));
    }
    batch = x.size(0);
    parts.push_back(reshape(x, {batch, obs_horizon, shape_numel(key_shapes[i])}));
  }
  return parts.size() == 1 ? parts[0] : concat(parts, 2);
}

TypedObservations type_observations(const PolicyShapes& shapes,
                                    const std::vector<std::string>& keys,
                                    const equi::CyclicGroup& group, const std::string& encoder) {
  std::vector<const PlanarLayout*> layouts;
  std::vector<Shape> key_shapes;
  int64_t step_dim = 0;
  for (const std::string& key : keys) {
    const ObservationSpec& spec = shapes.observations.at(key);
    const int64_t numel = shape_numel(spec.shape);
    // A key with no rotation layout at all is one the task declares not equivariant: say so,
    // rather than count entries (this is found when the policy is built, before any step).
    if (spec.layout.dim() == 0 && numel > 0) {
      throw UserError(encoder + ": observation '" + key +
                      "' does not turn with the scene (declared not equivariant by its task, or by "
                      "data.symmetry), "
                      "so an equivariant encoder cannot type it; leave it out of data.obs_keys "
                      "(or of the encoder's keys)");
    }
    if (spec.layout.dim() != numel) {
      throw UserError(encoder + ": observation '" + key + "' has " + std::to_string(numel) +
                      " values per step but its rotation layout covers " +
                      std::to_string(spec.layout.dim()) + " (" + spec.layout.to_string() +
                      "); the task must say how every entry rotates");
    }
    spec.layout.check_valid();
    key_shapes.push_back(spec.shape);
    layouts.push_back(&spec.layout);
    step_dim += numel;
  }
  const equi::FieldType pair = equi::ActionFieldLayout::planar_vector_type(group);
  std::vector<equi::Representation> reps;
  std::vector<int64_t> flat_index;
  for (int64_t s = 0; s < shapes.obs_horizon; ++s) {
    int64_t offset = s * step_dim;
    for (const PlanarLayout* layout : layouts) {
      for (auto [x, y] : layout->vectors) {
        for (const auto& rep : pair.representations()) reps.push_back(rep);
        flat_index.push_back(offset + x);
        flat_index.push_back(offset + y);
      }
      for (int64_t sc : layout->scalars) {
        reps.push_back(equi::Representation::trivial(group));
        flat_index.push_back(offset + sc);
      }
      offset += layout->dim();
    }
  }
  return {equi::FieldType(group, std::move(reps)), std::move(flat_index), std::move(key_shapes),
          step_dim};
}

}  // namespace efflow
