// How the entries of an action (or state) vector transform under C_N: the permutation from
// action dims to a FieldType whose fields are contiguous.
//
// The robot action of EquiDiff / EfficientFlow is 10-D: position (x, y, z), the 6D rotation
// = first two rows of the rotation matrix (R00, R01, R02, R10, R11, R12), gripper. A rotation
// by g about the vertical axis turns (x, y) and the column pairs (R00, R10), (R01, R11),
// (R02, R12) as rho_1 and leaves z and the gripper invariant, so in field order
//   channel: 0 1 | 2   3   | 4   5   | 6   7   | 8 | 9
//   action:  x y | R00 R10 | R01 R11 | R02 R12 | z | gripper
// i.e. 4 rho_1 + 2 rho_0. For C2, rho_1 is two sign fields; for C1 everything is trivial.
#pragma once

#include <vector>

#include "efflow/equi/field_type.h"

namespace efflow::equi {

struct EFFLOW_EXPORT ActionFieldLayout {
  FieldType type;
  // field_to_action[c] = the action dim that holds channel c of `type` (a permutation).
  std::vector<int64_t> field_to_action;

  // Throws UserError unless field_to_action is a permutation of 0..type.size()-1.
  ActionFieldLayout(FieldType type, std::vector<int64_t> field_to_action);

  // The 10-D robot action above: x y z R00 R01 R02 R10 R11 R12 gripper.
  static ActionFieldLayout robot_pose_action(const CyclicGroup& group);
  // The field type that a planar vector (x, y) has for `group`: irrep1 for N >= 3, two sign
  // fields for N = 2, two trivial fields for N = 1.
  static FieldType planar_vector_type(const CyclicGroup& group);

  int64_t action_dim() const { return type.size(); }
  // actions [..., Da] in action order -> typed [..., Da] in field order, and back.
  GeometricTensor to_fields(const Tensor& actions) const;
  Tensor to_actions(const Tensor& fields) const;
  // The action of g on actions given in action order.
  Tensor transform_actions(const Tensor& actions, int g) const;

 private:
  std::vector<int64_t> action_to_field_;
};

}  // namespace efflow::equi
