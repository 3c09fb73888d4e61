// Diffusion Policy's ConditionalUnet1D (diffusion_policy/model/diffusion/conditional_unet1d.py),
// the velocity / noise network of every policy here, and its building blocks. Parameter names
// equal the PyTorch class's state_dict names, so its weights load by name.
//
// Shapes: sample [B, T, Da], timestep [B] (or one value for all), global condition [B, Dg];
// T must be divisible by 2^(levels - 1). Inside, the activations are batch innermost, [C, T, B]
// (SequenceLayout::kBatchInnermost): the sample is moved there once and back at the end, and
// every block below takes and returns that layout, so no convolution transposes its input or
// output.
#pragma once

#include <memory>
#include <vector>

#include "efflow/nn/activation.h"
#include "efflow/nn/conv.h"
#include "efflow/nn/linear.h"
#include "efflow/nn/module.h"
#include "efflow/nn/normalization.h"
#include "efflow/nn/sequential.h"

namespace efflow::nn {

// Conv1d(k, padding k/2) -> GroupNorm(n_groups) -> Mish, as "block.0", "block.1", "block.2".
// x [Cin, T, B] -> [Cout, T, B].
class EFFLOW_EXPORT Conv1dBlock : public UnaryModule {
 public:
  Conv1dBlock(int64_t in_channels, int64_t out_channels, int64_t kernel_size, int64_t n_groups,
              Rng& rng);
  std::string type_name() const override { return "Conv1dBlock"; }
  Tensor forward(const Tensor& x) const override;

 private:
  std::shared_ptr<Conv1d> conv_;
  std::shared_ptr<GroupNorm> norm_;
};

// Two Conv1dBlocks with FiLM conditioning between them and a residual connection (1x1 conv when
// the channel count changes). With cond_predict_scale the condition gives a per-channel scale
// and bias (out = scale * h + bias); otherwise only a bias.
class EFFLOW_EXPORT ConditionalResidualBlock1D : public Module {
 public:
  ConditionalResidualBlock1D(int64_t in_channels, int64_t out_channels, int64_t cond_dim,
                             int64_t kernel_size, int64_t n_groups, bool cond_predict_scale,
                             Rng& rng);
  std::string type_name() const override { return "ConditionalResidualBlock1D"; }
  // x [Cin, T, B], mish_cond = mish(cond) [B, cond_dim] -> [Cout, T, B]. The cond encoder is
  // Mish then Linear, as Diffusion Policy's; every block of a UNet applies it to the same
  // condition, so the UNet computes the Mish once and hands it to each block.
  Tensor forward(const Tensor& x, const Tensor& mish_cond) const;

 private:
  int64_t out_channels_;
  bool cond_predict_scale_;
  std::shared_ptr<Conv1dBlock> block0_;
  std::shared_ptr<Conv1dBlock> block1_;
  std::shared_ptr<Linear> cond_linear_;
  std::shared_ptr<Conv1d> residual_conv_;  // null when in == out channels
};

// Conv1d(dim, dim, 3, stride 2, padding 1): halves the length ([C, T, B] -> [C, T/2, B]).
class EFFLOW_EXPORT Downsample1d : public UnaryModule {
 public:
  Downsample1d(int64_t dim, Rng& rng);
  std::string type_name() const override { return "Downsample1d"; }
  Tensor forward(const Tensor& x) const override { return conv_->forward(x); }

 private:
  std::shared_ptr<Conv1d> conv_;
};

// ConvTranspose1d(dim, dim, 4, stride 2, padding 1): doubles the length ([C, T, B] -> [C, 2T, B]).
class EFFLOW_EXPORT Upsample1d : public UnaryModule {
 public:
  Upsample1d(int64_t dim, Rng& rng);
  std::string type_name() const override { return "Upsample1d"; }
  Tensor forward(const Tensor& x) const override { return conv_->forward(x); }

 private:
  std::shared_ptr<ConvTranspose1d> conv_;
};

struct ConditionalUnet1DOptions {
  int64_t input_dim = 10;       // action dimension Da
  int64_t global_cond_dim = 0;  // 0: no global condition
  int64_t diffusion_step_embed_dim = 256;
  std::vector<int64_t> down_dims = {256, 512, 1024};
  int64_t kernel_size = 5;  // odd, so that padding k/2 keeps the length
  int64_t n_groups = 8;
  bool cond_predict_scale = true;  // FiLM scale and bias (Diffusion Policy's configs use true)
};

class EFFLOW_EXPORT ConditionalUnet1D : public Module {
 public:
  // Throws UserError for options that cannot build a network (names the option).
  ConditionalUnet1D(const ConditionalUnet1DOptions& options, Rng& rng);
  std::string type_name() const override { return "ConditionalUnet1D"; }
  // sample [B, T, Da], timestep [B] or [] / [1] (broadcast), global_cond [B, Dg] (undefined
  // when global_cond_dim is 0) -> [B, T, Da].
  Tensor forward(const Tensor& sample, const Tensor& timestep, const Tensor& global_cond) const;
  // The diffusion_step_encoder applied to timestep [B] or [] / [1] -> [B or 1,
  // diffusion_step_embed_dim]. Split from forward() so that callers can add a second embedding
  // (MeanFlow's r) before the FiLM layers see it.
  Tensor time_embedding(const Tensor& timestep) const;
  // forward() with a precomputed time embedding [B, E] or [1, E] (broadcast over the batch,
  // like a single timestep): forward(s, t, c) == forward_with_time_embedding(s,
  // time_embedding(t), c).
  Tensor forward_with_time_embedding(const Tensor& sample, const Tensor& time_embedding,
                                     const Tensor& global_cond) const;
  const ConditionalUnet1DOptions& options() const { return options_; }

 private:
  struct Level {
    std::shared_ptr<ConditionalResidualBlock1D> res1;
    std::shared_ptr<ConditionalResidualBlock1D> res2;
    std::shared_ptr<UnaryModule> resample;  // Downsample1d / Upsample1d / Identity
  };
  ConditionalUnet1DOptions options_;
  std::shared_ptr<Sequential> diffusion_step_encoder_;
  std::vector<std::shared_ptr<ConditionalResidualBlock1D>> mid_;
  std::vector<Level> down_;
  std::vector<Level> up_;
  std::shared_ptr<Sequential> final_conv_;
};

}  // namespace efflow::nn
