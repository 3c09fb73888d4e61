#include "efflow/nn/conv.h"

#include "efflow/nn/init.h"

namespace efflow::nn {
namespace {
void check_channels(const char* layer, int64_t in, int64_t out, int64_t groups) {
  EFFLOW_CHECK(in > 0 && out > 0 && groups > 0 && in % groups == 0 && out % groups == 0)
      << layer << ": channels " << in << " -> " << out << " must be positive multiples of groups "
      << groups;
}
}  // namespace

Conv1d::Conv1d(int64_t in_channels, int64_t out_channels, int64_t kernel_size, Rng& rng,
               const Conv1dOptions& options, bool bias)
    : options_(options) {
  check_channels("Conv1d", in_channels, out_channels, options.groups);
  weight_ = register_parameter(
      "weight", default_weight({out_channels, in_channels / options.groups, kernel_size}, rng));
  if (bias)
    bias_ = register_parameter("bias", default_bias(out_channels, fan_in(weight_.shape()), rng));
}

Tensor Conv1d::forward(const Tensor& x) const { return conv1d(x, weight_, bias_, options_); }

ConvTranspose1d::ConvTranspose1d(int64_t in_channels, int64_t out_channels, int64_t kernel_size,
                                 Rng& rng, const ConvTranspose1dOptions& options, bool bias)
    : options_(options) {
  check_channels("ConvTranspose1d", in_channels, out_channels, options.groups);
  weight_ = register_parameter(
      "weight", default_weight({in_channels, out_channels / options.groups, kernel_size}, rng));
  if (bias)
    bias_ = register_parameter("bias", default_bias(out_channels, fan_in(weight_.shape()), rng));
}

Tensor ConvTranspose1d::forward(const Tensor& x) const {
  return conv_transpose1d(x, weight_, bias_, options_);
}

Conv2d::Conv2d(int64_t in_channels, int64_t out_channels, std::array<int64_t, 2> kernel_size,
               Rng& rng, const Conv2dOptions& options, bool bias)
    : options_(options) {
  check_channels("Conv2d", in_channels, out_channels, options.groups);
  weight_ = register_parameter("weight", default_weight({out_channels, in_channels / options.groups,
                                                         kernel_size[0], kernel_size[1]},
                                                        rng));
  if (bias)
    bias_ = register_parameter("bias", default_bias(out_channels, fan_in(weight_.shape()), rng));
}

Tensor Conv2d::forward(const Tensor& x) const { return conv2d(x, weight_, bias_, options_); }

}  // namespace efflow::nn
