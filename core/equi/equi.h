// core/equi: exact equivariance to the cyclic rotation group C_N (rotations of a manipulation
// scene about the vertical axis). Depends on core/tensor and core/nn only. Include this
// header for all of it, or the one header of the concept you need:
//
//   group.h           CyclicGroup C_N, its irreps rho_k and the regular representation
//   field_type.h      FieldType (direct sum of representations), GeometricTensor (typed tensor)
//   action_layout.h   which action / state dims form which fields (the 10-D robot action)
//   intertwiner.h     bases of equivariant linear maps; the basis expansion; the weight cache
//   module.h          EquiModule (typed in -> typed out, checked), EquiSequential
//   equi_linear.h     EquiLinear (lifting, projection, regular -> regular)
//   nonlinearity.h    pointwise nonlinearities on trivial / regular fields
//   normalization.h   EquiGroupNorm
//   pooling.h         GroupPooling (max, mean over each regular field)
//   fold.h            the group-into-batch view [B, T, C*N] <-> [B*N, T, C]
//   conv2d.h          EquiConv2d with steerable filters
//   image_rotation.h  rotating images and typed images by a group element
//   unet1d.h          EquiConditionalUnet1D (EquiDiff / EfficientFlow velocity network)
//   check.h           check_equivariance for state and image modules
//   selfcheck.h       the one-screen equivariance summary of `efflow selfcheck`
#pragma once

#include "efflow/equi/action_layout.h"
#include "efflow/equi/check.h"
#include "efflow/equi/conv2d.h"
#include "efflow/equi/equi_linear.h"
#include "efflow/equi/field_type.h"
#include "efflow/equi/fold.h"
#include "efflow/equi/group.h"
#include "efflow/equi/image_rotation.h"
#include "efflow/equi/intertwiner.h"
#include "efflow/equi/module.h"
#include "efflow/equi/nonlinearity.h"
#include "efflow/equi/normalization.h"
#include "efflow/equi/pooling.h"
#include "efflow/equi/selfcheck.h"
#include "efflow/equi/unet1d.h"
