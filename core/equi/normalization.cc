#include "efflow/equi/normalization.h"

#include "efflow/tensor/ops.h"

namespace efflow::equi {

EquiGroupNorm::EquiGroupNorm(const FieldType& type, int64_t num_groups, double eps, bool affine)
    : EquiModule(type, type), num_groups_(num_groups), eps_(eps) {
  if (!type.is_permutation_type()) {
    throw UserError("EquiGroupNorm: field type " + type.name() +
                    " has fields that are neither trivial nor regular");
  }
  if (num_groups < 1 || type.size() % num_groups != 0) {
    throw UserError("EquiGroupNorm: " + std::to_string(type.size()) + " channels of " +
                    type.name() + " cannot be split into " + std::to_string(num_groups) +
                    " equal groups");
  }
  const int64_t group_size = type.size() / num_groups;
  for (int64_t f = 0; f < type.num_fields(); ++f) {
    const int64_t begin = type.field_offset(f);
    const int64_t end = begin + type.representations()[f].size();
    if (begin / group_size != (end - 1) / group_size) {
      throw UserError("EquiGroupNorm: " + std::to_string(num_groups) + " groups of " +
                      std::to_string(group_size) + " channels would split field " +
                      std::to_string(f) + " of " + type.name());
    }
    for (int64_t c = begin; c < end; ++c) field_of_channel_.push_back(f);
  }
  if (affine) {
    weight_ = register_parameter("weight", Tensor::ones({type.num_fields()}));
    bias_ = register_parameter("bias", Tensor::zeros({type.num_fields()}));
  }
}

GeometricTensor EquiGroupNorm::forward(const GeometricTensor& x) const {
  check_input(x);
  const Tensor& t = x.tensor();
  const int64_t axis = x.channel_axis();
  if (axis == 0) throw UserError("EquiGroupNorm: the channel axis cannot be the batch axis");
  // group_norm wants [B, C, ...]; move the channel axis to 1 when it is elsewhere.
  Tensor moved = axis == 1 ? t : transpose(t, axis, 1);
  Tensor y = group_norm(moved, num_groups_, Tensor(), Tensor(), eps_);
  if (weight_.defined()) {
    Shape affine_shape(static_cast<size_t>(y.dim()), 1);
    affine_shape[1] = in_type().size();
    Tensor w = reshape(index_select(weight_, 0, field_of_channel_), affine_shape);
    Tensor b = reshape(index_select(bias_, 0, field_of_channel_), affine_shape);
    y = y * w + b;
  }
  if (axis != 1) y = transpose(y, axis, 1);
  return GeometricTensor(y, x.type(), axis);
}

}  // namespace efflow::equi
