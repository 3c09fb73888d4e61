// Convolution layers (1-D, transposed 1-D, 2-D) with PyTorch's parameter layout and names.
// Each forward is one call of the engine's convolution (core/tensor/ops_conv.cc).
#pragma once

#include "efflow/nn/module.h"
#include "efflow/tensor/ops.h"

namespace efflow::nn {

// x [B, Cin, T] -> [B, Cout, T'] (options.layout kBatchInnermost: [Cin, T, B] -> [Cout, T', B]);
// weight [Cout, Cin/groups, K], bias [Cout].
class EFFLOW_EXPORT Conv1d : public UnaryModule {
 public:
  Conv1d(int64_t in_channels, int64_t out_channels, int64_t kernel_size, Rng& rng,
         const Conv1dOptions& options = {}, bool bias = true);
  std::string type_name() const override { return "Conv1d"; }
  Tensor forward(const Tensor& x) const override;

  const Tensor& weight() const { return weight_; }
  const Tensor& bias() const { return bias_; }
  const Conv1dOptions& options() const { return options_; }

 private:
  Tensor weight_;
  Tensor bias_;
  Conv1dOptions options_;
};

// x [B, Cin, T] -> [B, Cout, T']; weight [Cin, Cout/groups, K] as in PyTorch, bias [Cout].
class EFFLOW_EXPORT ConvTranspose1d : public UnaryModule {
 public:
  ConvTranspose1d(int64_t in_channels, int64_t out_channels, int64_t kernel_size, Rng& rng,
                  const ConvTranspose1dOptions& options = {}, bool bias = true);
  std::string type_name() const override { return "ConvTranspose1d"; }
  Tensor forward(const Tensor& x) const override;

  const Tensor& weight() const { return weight_; }
  const Tensor& bias() const { return bias_; }

 private:
  Tensor weight_;
  Tensor bias_;
  ConvTranspose1dOptions options_;
};

// x [B, Cin, H, W] -> [B, Cout, H', W']; weight [Cout, Cin/groups, KH, KW], bias [Cout].
class EFFLOW_EXPORT Conv2d : public UnaryModule {
 public:
  Conv2d(int64_t in_channels, int64_t out_channels, std::array<int64_t, 2> kernel_size, Rng& rng,
         const Conv2dOptions& options = {}, bool bias = true);
  std::string type_name() const override { return "Conv2d"; }
  Tensor forward(const Tensor& x) const override;

  const Tensor& weight() const { return weight_; }
  const Tensor& bias() const { return bias_; }

 private:
  Tensor weight_;
  Tensor bias_;
  Conv2dOptions options_;
};

}  // namespace efflow::nn
