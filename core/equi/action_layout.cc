#include "efflow/equi/action_layout.h"

#include "efflow/tensor/ops.h"

namespace efflow::equi {

ActionFieldLayout::ActionFieldLayout(FieldType type_in, std::vector<int64_t> field_to_action_in)
    : type(std::move(type_in)), field_to_action(std::move(field_to_action_in)) {
  const int64_t n = type.size();
  action_to_field_.assign(static_cast<size_t>(n), -1);
  if (static_cast<int64_t>(field_to_action.size()) != n) {
    throw UserError("ActionFieldLayout: " + std::to_string(field_to_action.size()) +
                    " indices for field type " + type.name() + " of size " + std::to_string(n));
  }
  for (int64_t c = 0; c < n; ++c) {
    const int64_t a = field_to_action[c];
    if (a < 0 || a >= n || action_to_field_[a] != -1) {
      throw UserError("ActionFieldLayout: field_to_action must be a permutation of 0.." +
                      std::to_string(n - 1) + "; entry " + std::to_string(c) + " is " +
                      std::to_string(a));
    }
    action_to_field_[a] = c;
  }
}

FieldType ActionFieldLayout::planar_vector_type(const CyclicGroup& group) {
  if (group.order() >= 3) return FieldType(group, {Representation::irrep(group, 1)});
  if (group.order() == 2) return FieldType::repeated(Representation::irrep(group, 1), 2);
  return FieldType::trivial(group, 2);
}

ActionFieldLayout ActionFieldLayout::robot_pose_action(const CyclicGroup& group) {
  const FieldType pair = planar_vector_type(group);
  const FieldType type = pair + pair + pair + pair + FieldType::trivial(group, 2);
  // x y | R00 R10 | R01 R11 | R02 R12 | z | gripper, in the action order
  // x y z R00 R01 R02 R10 R11 R12 gripper.
  return ActionFieldLayout(type, {0, 1, 3, 6, 4, 7, 5, 8, 2, 9});
}

GeometricTensor ActionFieldLayout::to_fields(const Tensor& actions) const {
  if (actions.dim() < 1 || actions.size(-1) != type.size()) {
    throw UserError("ActionFieldLayout: actions " + shape_string(actions.shape()) + " need " +
                    std::to_string(type.size()) + " entries on the last axis");
  }
  return GeometricTensor(index_select(actions, actions.dim() - 1, field_to_action), type, -1);
}

Tensor ActionFieldLayout::to_actions(const Tensor& fields) const {
  if (fields.dim() < 1 || fields.size(-1) != type.size()) {
    throw UserError("ActionFieldLayout: fields " + shape_string(fields.shape()) + " need " +
                    std::to_string(type.size()) + " entries on the last axis");
  }
  return index_select(fields, fields.dim() - 1, action_to_field_);
}

Tensor ActionFieldLayout::transform_actions(const Tensor& actions, int g) const {
  return to_actions(to_fields(actions).transform_channels(g).tensor());
}

}  // namespace efflow::equi
