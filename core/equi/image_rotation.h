// Rotating images and typed image fields by an element of C_N.
//
// The plane's coordinates on a pixel grid: x = col - (W-1)/2 to the right, y = (H-1)/2 - row
// up, rotations counter-clockwise about the image centre. EquiConv2d samples its filters in the
// same coordinates, so a rotated input gives the rotated output. Quarter turns of a square
// image are exact pixel permutations; other angles are bilinear interpolation, with zeros where
// the source falls outside the image (so only a centred disk is meaningful: circular_mask).
#pragma once

#include "efflow/equi/field_type.h"

namespace efflow::equi {

// out(p) = in(R_g^{-1} p) for every channel of x [B, C, H, W] (or [C, H, W]); no channel
// action. Not differentiable (for checks and data augmentation). Quarter turns need H == W.
EFFLOW_EXPORT Tensor rotate_image_plane(const Tensor& x, const CyclicGroup& group, int g);

// The full action on a typed image (channel axis 1 of [B, C, H, W]): spatial rotation and
// rho(g) on the channels.
EFFLOW_EXPORT GeometricTensor rotate_image(const GeometricTensor& x, int g);

// [H, W] of ones inside the centred disk of `radius` pixels (distance from the centre <=
// radius), zeros outside; dtype float32 unless given.
EFFLOW_EXPORT Tensor circular_mask(int64_t height, int64_t width, double radius,
                                   DType dtype = DType::kFloat32);

}  // namespace efflow::equi
