// The conditional path shared by the flow-matching objectives (reference convention: t = 0 is
// noise, t = 1 is data): x_t = t x1 + (1 - t) x0 with target velocity x1 - x0. Also MeanFlow's
// time derivative of the average velocity, which its objective's target needs.
#pragma once

#include <vector>

#include "efflow/base/params.h"
#include "efflow/policy/velocity_field.h"
#include "efflow/tensor/tensor.h"

namespace efflow {

// t ~ U(0, 1) * (1 - eps) + eps, shape [batch], as the reference code draws it.
EFFLOW_EXPORT Tensor sample_flow_time(int64_t batch, double eps, Rng& rng,
                                      DType dtype = DType::kFloat32);

// The training times of a flow objective on [eps, 1]. `uniform` is the reference's (and draws
// from the generator exactly as sample_flow_time does); the others put more of the batch where
// the one-step map x_eps -> x_eps + (1 - eps) v is learnt (t near eps), which Euler at NFE 1 uses
// alone:
//   logit_normal:     t = eps + (1 - eps) sigmoid(mean + std n), n ~ N(0, 1)
//   near_eps_mixture: with probability `near_eps_fraction` t ~ U(eps, eps + near_eps_width),
//                     otherwise uniform on [eps, 1]
struct EFFLOW_EXPORT FlowTimeDistribution {
  enum class Kind { kUniform, kLogitNormal, kNearEpsMixture };
  Kind kind = Kind::kUniform;
  double eps = 0.01;
  double logit_mean = 0.0, logit_std = 1.0;
  double near_eps_fraction = 0.25, near_eps_width = 0.05;

  // From the parameters flow_time_param_specs() declares.
  static FlowTimeDistribution from_params(const Params& p);
  // [batch] times in `dtype`.
  Tensor sample(int64_t batch, Rng& rng, DType dtype) const;
};

// The parameters every flow-matching objective shares (cfm, fabo, consistency_fm): eps, the
// t schedule (FlowTimeDistribution) and time_embedding_scale. Declared once so that each
// objective documents and validates them the same way.
EFFLOW_EXPORT std::vector<ParamSpec> flow_time_param_specs();
// The time_embedding_scale parameter alone (MeanFlow draws its own times).
EFFLOW_EXPORT ParamSpec time_embedding_scale_param_spec();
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
// It is the five-point stencil (8 (u(h) - u(-h)) - (u(2h) - u(-2h))) / 12h with
// u(s) = u(z + s v, r, t + s), i.e. Richardson extrapolation of two central differences. Why:
// the fields embed 99 t in sinusoids of frequency up to 1, so u has components sin(w t) with w
// up to 99 (more through the nonlinearities). A central difference returns w cos(w t) scaled by
// sin(w h)/(w h) = 1 - (w h)^2/6 + ...: 4% low at h = 5e-3 on the top frequency (measured on
// the whole du/dt against a float64 reference: 2.9% for the mlp field, 4.6-7% for unet1d). The
// stencil's factor is 1 - (w h)^4/30 + ...: 3e-6 at h = 1e-3, so what is left is float32
// rounding, mostly of t +- s and z +- s v themselves (~6e-8 / h relative). Measured at
// h = 1e-3: 5e-5 .. 1.2e-4 (mlp and unet1d, float32). The alternatives: no forward mode in the
// engine; a float64 difference would need a float64 copy of the weights every step (the field is
// const and Module::to() converts in place); a smaller float32 central step cannot get below ~3e-4
// on these fields (h = 2.5e-4 .. 5e-4, truncation and rounding then balance). The stencil costs two
// more no-grad forward passes (unet1d [64, 128, 256], batch 80: the training step goes from ~170 to
// ~230 ms on one core), for 3-5x less error than the best central step.
EFFLOW_EXPORT Tensor mean_flow_time_derivative(const VelocityField& field, const Tensor& z,
                                               const Tensor& r, const Tensor& t,
                                               const Tensor& condition, const Tensor& v,
                                               double step);

}  // namespace efflow
