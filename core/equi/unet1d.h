// EquiConditionalUnet1D: the equivariant velocity / noise network of EquiDiff and
// EfficientFlow (reference-notes.md, "Network").
//
//   actions [B, T, Da] --layout--> typed (4 rho_1 + 2 rho_0) --EquiLinear + ReLU--> C regular
//   fields [B, T, C*N] --fold--> [B*N, T, C] --one shared nn::ConditionalUnet1D--> [B*N, T, C]
//   --unfold--> [B, T, C*N] --EquiLinear--> action fields --layout--> [B, T, Da]
// with the condition (Cc regular fields, [B, Cc*N]) folded the same way ([B*N, Cc]) and the
// timestep repeated per slice. A rotation permutes the slices, and the UNet treats every slice
// alike, so the whole map is exactly equivariant. Submodule names follow EquiDiff's
// (enc_a, unet, out_layer).
//
// Cost: the shared UNet sees B*N sequences, so a step costs about N times a plain UNet of the
// same down_dims (measured on this machine, C8, 64 fields, [64, 128, 256], one thread:
// no-grad forward at B = 5 about 0.3 s, forward + backward at B = 64 about 14 s, under load).
#pragma once

#include <memory>

#include "efflow/equi/action_layout.h"
#include "efflow/equi/equi_linear.h"
#include "efflow/nn/conditional_unet1d.h"

namespace efflow::equi {

struct EquiConditionalUnet1DOptions {
  int group_order = 8;               // C_N
  int64_t action_embed_fields = 64;  // C: regular fields per step = UNet channels per slice
  int64_t cond_fields = 0;           // Cc: regular fields of the global condition (0: none)
  int64_t diffusion_step_embed_dim = 128;
  std::vector<int64_t> down_dims = {512, 1024, 2048};
  int64_t kernel_size = 5;
  int64_t n_groups = 8;
  bool cond_predict_scale = true;
};

class EFFLOW_EXPORT EquiConditionalUnet1D : public nn::Module {
 public:
  // `layout` gives the action's field type (robot_pose_action for the 10-D robot action).
  EquiConditionalUnet1D(const EquiConditionalUnet1DOptions& options,
                        const ActionFieldLayout& layout, Rng& rng);
  std::string type_name() const override { return "EquiConditionalUnet1D"; }

  // sample [B, T, Da] in action order, timestep [B] or a single value, global_cond
  // [B, Cc*N] (Cc regular fields; undefined when cond_fields is 0) -> [B, T, Da].
  Tensor forward(const Tensor& sample, const Tensor& timestep, const Tensor& global_cond) const;
  // The typed form: sample in field order (layout.type), condition typed -> field order.
  GeometricTensor forward(const GeometricTensor& sample, const Tensor& timestep,
                          const GeometricTensor* global_cond,
                          const Tensor& extra_time_embedding = Tensor()) const;
  // Second time input (MeanFlow's r; used by plugins/fields/equi_unet1d): a per-sample
  // embedding [B or 1, diffusion_step_embed_dim], repeated for every group slice like the
  // timestep and added to the UNet's own time embedding. It is invariant, so equivariance holds.
  Tensor forward(const Tensor& sample, const Tensor& timestep, const Tensor& global_cond,
                 const Tensor& extra_time_embedding) const;

  const ActionFieldLayout& layout() const { return layout_; }
  const CyclicGroup& group() const { return group_; }
  FieldType condition_type() const { return FieldType::regular(group_, options_.cond_fields); }
  const EquiConditionalUnet1DOptions& options() const { return options_; }

 private:
  EquiConditionalUnet1DOptions options_;
  CyclicGroup group_;
  ActionFieldLayout layout_;
  std::shared_ptr<EquiLinear> enc_a_;
  std::shared_ptr<nn::ConditionalUnet1D> unet_;
  std::shared_ptr<EquiLinear> out_layer_;
};

}  // namespace efflow::equi
