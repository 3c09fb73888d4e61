// Conversions between the Bullet tasks' 7-D actions and the 10-D pose that EquiDiff and
// EfficientFlow predict, and of robomimic's quaternion observations to rotation rows.
//
//   task action (7):  [x, y, z, axis-angle (3), gripper]        (sim/task.h)
//   policy pose (10): [x, y, z, R00, R01, R02, R10, R11, R12, gripper]
//
// The 6-D rotation is the first two ROWS of the rotation matrix, as pytorch3d's
// matrix_to_rotation_6d and the reference code (the issue text says "columns"; the reference
// and PlanarLayout::pose10 use rows, whose column pairs (R0j, R1j) turn as planar vectors under a
// rotation about z, while a quaternion's components would turn at half the angle). Executing
// a predicted pose re-orthonormalises the two rows by Gram-Schmidt (rotation_6d_to_matrix).
//
// Depends on Eigen only.
#pragma once

#include <array>
#include <span>

#include "efflow_export.h"

namespace efflow {

constexpr int kTaskActionDim = 7;
constexpr int kPoseActionDim = 10;
constexpr int kRotation6dDim = 6;

// [x, y, z, rx, ry, rz, g] -> [x, y, z, R00..R02, R10..R12, g].
EFFLOW_EXPORT std::array<double, 10> pose10_from_task_action(std::span<const double> action7);
// The inverse, with Gram-Schmidt on the two rows (any non-degenerate 6-D input is accepted).
EFFLOW_EXPORT std::array<double, 7> task_action_from_pose10(std::span<const double> pose10);
// Unit quaternion (x, y, z, w), robomimic's order -> the first two rows of its matrix.
EFFLOW_EXPORT std::array<double, 6> rotation6d_from_quat_xyzw(std::span<const double> quat);

}  // namespace efflow
