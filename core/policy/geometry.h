// How a flat feature vector transforms under a rotation about the vertical (z) axis: the
// symmetry that equivariant policies use. Each pair (i, j) rotates as a planar vector
// (the irrep rho_1 of C_N); each listed scalar is invariant (rho_0). Every index appears once.
//
// Equivariant modules turn a PlanarLayout into a field type for their group; plain modules
// ignore it. Depends on core/tensor only.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "efflow_export.h"

namespace efflow {

struct EFFLOW_EXPORT PlanarLayout {
  std::vector<std::pair<int64_t, int64_t>> vectors;  // (x-like index, y-like index)
  std::vector<int64_t> scalars;

  int64_t dim() const { return static_cast<int64_t>(2 * vectors.size() + scalars.size()); }
  // InternalError unless the indices are exactly 0 .. dim()-1, each once.
  void check_valid() const;
  std::string to_string() const;

  // The robot action of the paper: position (3), 6D rotation = first two rows of the rotation
  // matrix (6), gripper (1). (x, y) and the column pairs (R00, R10), (R01, R11), (R02, R12)
  // rotate; z and the gripper do not.
  static PlanarLayout pose10();
  // A single planar vector (toy tasks): dims (0, 1).
  static PlanarLayout planar2();
  // `count` planar vectors laid out as (x0, y0, x1, y1, ...).
  static PlanarLayout planar_sequence(int64_t count);
  // Concatenation: other's indices are shifted by this->dim().
  PlanarLayout concat(const PlanarLayout& other) const;
};

}  // namespace efflow
