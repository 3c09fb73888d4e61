#include "efflow/equi/unet1d.h"

#include "efflow/equi/fold.h"
#include "efflow/tensor/ops.h"

namespace efflow::equi {

namespace {
const EquiConditionalUnet1DOptions& validated(const EquiConditionalUnet1DOptions& o) {
  if (o.action_embed_fields < 1) {
    throw UserError("EquiConditionalUnet1D: action_embed_fields must be >= 1, got " +
                    std::to_string(o.action_embed_fields));
  }
  if (o.cond_fields < 0) throw UserError("EquiConditionalUnet1D: cond_fields must be >= 0");
  return o;
}
}  // namespace

EquiConditionalUnet1D::EquiConditionalUnet1D(const EquiConditionalUnet1DOptions& options,
                                             const ActionFieldLayout& layout, Rng& rng)
    : options_(validated(options)), group_(options.group_order), layout_(layout) {
  if (!(layout_.type.group() == group_)) {
    throw UserError("EquiConditionalUnet1D: action layout is typed for " +
                    layout_.type.group().name() + " but group_order is " +
                    std::to_string(options.group_order));
  }
  const FieldType hidden = FieldType::regular(group_, options_.action_embed_fields);
  enc_a_ = register_module("enc_a", std::make_shared<EquiLinear>(layout_.type, hidden, rng));
  nn::ConditionalUnet1DOptions unet;
  unet.input_dim = options_.action_embed_fields;
  unet.global_cond_dim = options_.cond_fields;
  unet.diffusion_step_embed_dim = options_.diffusion_step_embed_dim;
  unet.down_dims = options_.down_dims;
  unet.kernel_size = options_.kernel_size;
  unet.n_groups = options_.n_groups;
  unet.cond_predict_scale = options_.cond_predict_scale;
  unet_ = register_module("unet", std::make_shared<nn::ConditionalUnet1D>(unet, rng));
  out_layer_ =
      register_module("out_layer", std::make_shared<EquiLinear>(hidden, layout_.type, rng));
}

GeometricTensor EquiConditionalUnet1D::forward(const GeometricTensor& sample,
                                               const Tensor& timestep,
                                               const GeometricTensor* global_cond,
                                               const Tensor& extra_time_embedding) const {
  if (sample.tensor().dim() != 3) {
    throw UserError("EquiConditionalUnet1D: sample must be [B, T, Da], got " +
                    shape_string(sample.shape()));
  }
  sample.expect(layout_.type, -1, "EquiConditionalUnet1D sample");
  const int64_t batch = sample.tensor().size(0);
  Tensor cond;
  if (options_.cond_fields > 0) {
    if (global_cond == nullptr) {
      throw UserError("EquiConditionalUnet1D: a global condition of " + condition_type().name() +
                      " is required");
    }
    global_cond->expect(condition_type(), -1, "EquiConditionalUnet1D global_cond");
    if (global_cond->tensor().dim() != 2 || global_cond->tensor().size(0) != batch) {
      throw UserError("EquiConditionalUnet1D: global_cond must be [B, Cc*N] with B = " +
                      std::to_string(batch) + ", got " + shape_string(global_cond->shape()));
    }
    cond = fold_group_into_batch(*global_cond);
  } else if (global_cond != nullptr) {
    throw UserError("EquiConditionalUnet1D: cond_fields is 0 but a global condition was given");
  }
  Tensor t = timestep;
  if (t.defined() && t.dim() == 1 && t.size(0) == batch && batch > 1) {
    t = repeat_for_group(t, group_);
  }
  GeometricTensor lifted = enc_a_->forward(sample);
  lifted = GeometricTensor(relu(lifted.tensor()), lifted.type(), -1);
  Tensor folded = fold_group_into_batch(lifted);
  Tensor out;
  if (extra_time_embedding.defined()) {
    Tensor extra = extra_time_embedding;
    if (extra.dim() == 2 && extra.size(0) == batch && batch > 1) {
      extra = repeat_for_group(extra, group_);
    }
    out = unet_->forward_with_time_embedding(folded, unet_->time_embedding(t) + extra, cond);
  } else {
    out = unet_->forward(folded, t, cond);
  }
  return out_layer_->forward(unfold_group_from_batch(out, group_));
}

Tensor EquiConditionalUnet1D::forward(const Tensor& sample, const Tensor& timestep,
                                      const Tensor& global_cond) const {
  return forward(sample, timestep, global_cond, Tensor());
}

Tensor EquiConditionalUnet1D::forward(const Tensor& sample, const Tensor& timestep,
                                      const Tensor& global_cond,
                                      const Tensor& extra_time_embedding) const {
  GeometricTensor typed = layout_.to_fields(sample);
  if (global_cond.defined()) {
    GeometricTensor cond(global_cond, condition_type(), -1);
    return layout_.to_actions(forward(typed, timestep, &cond, extra_time_embedding).tensor());
  }
  return layout_.to_actions(forward(typed, timestep, nullptr, extra_time_embedding).tensor());
}

}  // namespace efflow::equi
