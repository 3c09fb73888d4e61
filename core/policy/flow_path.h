// The conditional path shared by the flow-matching objectives (reference convention: t = 0 is
// noise, t = 1 is data): x_t = t x1 + (1 - t) x0 with target velocity x1 - x0. Also MeanFlow's
// time derivative of the average velocity, which its objective's target needs.
#pragma once

#include "efflow/policy/velocity_field.h"
#include "efflow/tensor/tensor.h"

namespace efflow {

// t ~ U(0, 1) * (1 - eps) + eps, shape [batch], as the reference code draws it.
EFFLOW_EXPORT Tensor sample_flow_time(int64_t batch, double eps, Rng& rng,
                                      DType dtype = DType::kFloat32);
// t [B] viewed as [B, 1, ..., 1] to broadcast against x of rank `rank`.
EFFLOW_EXPORT Tensor per_sample(const Tensor& t, int64_t rank);
// t x1 + (1 - t) x0 with t [B] broadcast over the other dimensions.
EFFLOW_EXPORT Tensor flow_interpolate(const Tensor& x0, const Tensor& x1, const Tensor& t);
// Per-sample mean over all but the first dimension: [B, ...] -> [B].
EFFLOW_EXPORT Tensor per_sample_mean(const Tensor& x);

// MeanFlow's du/dt: the JVP of u(z, r, t) = field.forward(z, t, condition, r) along the tangent
// (dz, dr, dt) = (v, 0, 1), in the field's dtype and without gradient (the target it feeds is
// stop-gradient). z, v [B, ...]; t, r [B]; step h > 0 (EFFLOW_CHECK).
//
// Why a five-point stencil, (8 (u(h) - u(-h)) - (u(2h) - u(-2h))) / 12h with
// u(s) = u(z + s v, r, t + s): the fields embed t * 99 in sinusoids of frequency up to 1, so u
// has components sin(w t) with w up to 99. A central difference returns w cos(w t) scaled by
// sin(w h)/(w h) = 1 - (w h)^2/6 + ...: at h = 5e-3 that is 4% low on the top frequencies.
// The stencil (Richardson extrapolation of two central differences) scales them by
// 1 - (w h)^4/30 + ...: 1.3e-4 at h = 2.5e-3. The alternatives cost more or are not at hand:
// the engine has no forward mode; a float64 central difference needs a float64 copy of the
// weights every step (the field is const and float32, Module::to() converts in place) and
// double-precision GEMMs; a smaller float32 step trades truncation for rounding (rounding error
// ~ 1e-7 |u| / h: at h = 5e-4, where truncation is 4e-4, it is already ~2e-4 |u|). The stencil
// costs two more no-grad forward passes and keeps the float32 rounding error at ~1e-7 |u| / h.
EFFLOW_EXPORT Tensor mean_flow_time_derivative(const VelocityField& field, const Tensor& z,
                                               const Tensor& r, const Tensor& t,
                                               const Tensor& condition, const Tensor& v,
                                               double step);

}  // namespace efflow
