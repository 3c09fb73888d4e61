#include "efflow/equi/pooling.h"

#include "efflow/tensor/ops.h"

namespace efflow::equi {

namespace {
FieldType pooled_type(const FieldType& type) {
  if (!type.is_permutation_type()) {
    throw UserError("GroupPooling: field type " + type.name() +
                    " has fields that are neither trivial nor regular");
  }
  return FieldType::trivial(type.group(), type.num_fields());
}
}  // namespace

GroupPooling::GroupPooling(const FieldType& type, Reduction reduction)
    : EquiModule(type, pooled_type(type)), reduction_(reduction) {}

GeometricTensor GroupPooling::forward(const GeometricTensor& x) const {
  check_input(x);
  const Tensor& t = x.tensor();
  const int64_t axis = x.channel_axis();
  const int n = in_type().group().order();
  auto reduce = [&](const Tensor& fields, int64_t components_axis) {
    return reduction_ == Reduction::kMax ? max(fields, components_axis)
                                         : mean(fields, {components_axis});
  };
  if (in_type().all_regular()) {
    // [..., C*N, ...] -> [..., C, N, ...] and reduce the N axis.
    Shape split = t.shape();
    split[axis] = in_type().num_fields();
    split.insert(split.begin() + axis + 1, n);
    return GeometricTensor(reduce(reshape(t, split), axis + 1), out_type(), axis);
  }
  // Mixed types: one slice per field (slow path; state encoders use few fields).
  std::vector<Tensor> parts;
  for (int64_t f = 0; f < in_type().num_fields(); ++f) {
    const int64_t begin = in_type().field_offset(f);
    const int64_t size = in_type().representations()[f].size();
    Tensor part = slice(t, axis, begin, begin + size);
    parts.push_back(size == 1 ? part
                              : (reduction_ == Reduction::kMax ? max(part, axis, true)
                                                               : mean(part, {axis}, true)));
  }
  return GeometricTensor(concat(parts, axis), out_type(), axis);
}

}  // namespace efflow::equi
