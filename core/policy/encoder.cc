#include "efflow/policy/encoder.h"

#include "efflow/tensor/ops.h"

namespace efflow {

Tensor gather_observation_steps(const TensorDict& observations,
                                const std::vector<std::string>& keys,
                                const std::vector<Shape>& key_shapes, int64_t obs_horizon,
                                const std::string& encoder) {
  EFFLOW_CHECK(!keys.empty() && keys.size() == key_shapes.size()) << encoder << ": keys/shapes";
  std::vector<Tensor> parts;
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

}  // namespace efflow
