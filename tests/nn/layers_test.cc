// The small layers: each forward is its op with the layer's own parameters, shapes follow
// PyTorch, and the UNet's other configurations (bias-only FiLM, no global condition) run.
#include <gtest/gtest.h>

#include <cmath>

#include "efflow/nn/activation.h"
#include "efflow/nn/conditional_unet1d.h"
#include "efflow/nn/conv.h"
#include "efflow/nn/embedding.h"
#include "efflow/nn/linear.h"
#include "efflow/nn/normalization.h"
#include "efflow/nn/sequential.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"

namespace efflow::nn {
namespace {

TEST(Linear, IsXTimesWeightTransposedPlusBias) {
  Rng rng(1);
  Linear lin(3, 2, rng);
  Tensor x = Tensor::randn({4, 3}, rng);
  std::vector<double> y = lin.forward(x).to_vector(), xv = x.to_vector();
  std::vector<double> w = lin.weight().to_vector(), b = lin.bias().to_vector();
  for (int i = 0; i < 4; ++i)
    for (int o = 0; o < 2; ++o) {
      double expected = b[o];
      for (int k = 0; k < 3; ++k) expected += xv[i * 3 + k] * w[o * 3 + k];
      EXPECT_NEAR(y[i * 2 + o], expected, 1e-5);
    }
  EXPECT_EQ(Linear(3, 2, rng, /*bias=*/false).named_parameters().size(), 1u);
}

TEST(Conv, ShapesAndParameterLayoutFollowPyTorch) {
  Rng rng(2);
  Conv1d down(8, 8, 3, rng, Conv1dOptions{.stride = 2, .padding = 1});
  EXPECT_EQ(down.weight().shape(), (Shape{8, 8, 3}));
  EXPECT_EQ(down.forward(Tensor::randn({2, 8, 16}, rng)).shape(), (Shape{2, 8, 8}));
  ConvTranspose1d up(8, 4, 4, rng, ConvTranspose1dOptions{.stride = 2, .padding = 1});
  EXPECT_EQ(up.weight().shape(), (Shape{8, 4, 4}));
  EXPECT_EQ(up.forward(Tensor::randn({2, 8, 8}, rng)).shape(), (Shape{2, 4, 16}));
  Conv2d conv(3, 6, {3, 3}, rng, Conv2dOptions{.stride = {2, 2}, .padding = {1, 1}});
  EXPECT_EQ(conv.weight().shape(), (Shape{6, 3, 3, 3}));
  EXPECT_EQ(conv.forward(Tensor::randn({1, 3, 10, 10}, rng)).shape(), (Shape{1, 6, 5, 5}));
  Conv1d grouped(8, 4, 1, rng, Conv1dOptions{.groups = 2});
  EXPECT_EQ(grouped.weight().shape(), (Shape{4, 4, 1}));
}

TEST(Normalization, LayerNormAndGroupNormNormalise) {
  Rng rng(3);
  Tensor x = Tensor::randn({2, 4, 6}, rng) * 3.0 + 1.0;
  LayerNorm ln({6});
  std::vector<double> y = ln.forward(x).to_vector();
  for (int row = 0; row < 8; ++row) {
    double m = 0, v = 0;
    for (int j = 0; j < 6; ++j) m += y[row * 6 + j] / 6;
    for (int j = 0; j < 6; ++j) v += (y[row * 6 + j] - m) * (y[row * 6 + j] - m) / 6;
    EXPECT_NEAR(m, 0.0, 1e-5);
    EXPECT_NEAR(v, 1.0, 1e-3);
  }
  GroupNorm gn(2, 4);
  std::vector<double> z = gn.forward(x).to_vector();
  double m = 0;
  for (int j = 0; j < 12; ++j) m += z[j] / 12;  // sample 0, group 0
  EXPECT_NEAR(m, 0.0, 1e-5);
  EXPECT_THROW(GroupNorm(3, 4), UserError);
}

TEST(Activations, ModulesApplyTheirOps) {
  Rng rng(4);
  Tensor x = Tensor::randn({5}, rng);
  EXPECT_EQ(Mish().forward(x).to_vector(), mish(x).to_vector());
  EXPECT_EQ(ReLU().forward(x).to_vector(), relu(x).to_vector());
  EXPECT_EQ(SiLU().forward(x).to_vector(), silu(x).to_vector());
  EXPECT_EQ(Identity().forward(x).to_vector(), x.to_vector());
  std::vector<double> v = x.to_vector(), m = Mish().forward(x).to_vector();
  for (size_t i = 0; i < v.size(); ++i)
    EXPECT_NEAR(m[i], v[i] * std::tanh(std::log1p(std::exp(v[i]))), 1e-6);
}

TEST(SinusoidalPosEmb, MatchesDiffusionPolicyFormula) {
  SinusoidalPosEmb emb(8);
  Tensor t = Tensor::from_vector({2}, {0.0, 3.0}, DType::kFloat64);
  std::vector<double> y = emb.forward(t).to_vector();
  for (int i = 0; i < 4; ++i) {
    const double f = std::exp(-std::log(10000.0) * i / 3.0);
    EXPECT_NEAR(y[8 + i], std::sin(3.0 * f), 1e-12);
    EXPECT_NEAR(y[8 + 4 + i], std::cos(3.0 * f), 1e-12);
    EXPECT_NEAR(y[4 + i], 1.0, 1e-12);  // cos(0)
  }
  EXPECT_THROW(SinusoidalPosEmb(5), UserError);
}

// The residual block takes batch-innermost activations ([C, T, B]); it equals Diffusion
// Policy's block written with the batch-first ops, in both FiLM modes (scale and bias, or bias
// only), values and input gradient.
TEST(ConditionalResidualBlock1D, BatchInnermostEqualsTheBatchFirstDefinition) {
  for (const bool predict_scale : {true, false}) {
    SCOPED_TRACE(predict_scale ? "scale and bias" : "bias only");
    Rng rng(9);
    const int64_t batch = 3, cin = 4, cout = 8, length = 6, cond_dim = 5;
    ConditionalResidualBlock1D block(cin, cout, cond_dim, 3, 2, predict_scale, rng);
    const Tensor x = Tensor::randn({batch, cin, length}, rng, DType::kFloat64);
    const Tensor cond = Tensor::randn({batch, cond_dim}, rng, DType::kFloat64);
    block.to(DType::kFloat64);
    auto p = [&](const std::string& name) { return block.find_tensor(name); };
    auto conv_block = [&](const Tensor& h, const std::string& at) {
      const Tensor c =
          conv1d(h, p(at + ".block.0.weight"), p(at + ".block.0.bias"), {.padding = 1});
      return mish(group_norm(c, 2, p(at + ".block.1.weight"), p(at + ".block.1.bias")));
    };
    Tensor xf = x.detach().clone().set_requires_grad();
    Tensor h = conv_block(xf, "blocks.0");
    const Tensor embed = linear(mish(cond), p("cond_encoder.1.weight"), p("cond_encoder.1.bias"));
    if (predict_scale) {
      h = h * reshape(slice(embed, 1, 0, cout), {batch, cout, 1}) +
          reshape(slice(embed, 1, cout, 2 * cout), {batch, cout, 1});
    } else {
      h = h + reshape(embed, {batch, cout, 1});
    }
    const Tensor want =
        conv_block(h, "blocks.1") + conv1d(xf, p("residual_conv.weight"), p("residual_conv.bias"));
    Tensor xi = x.detach().clone().set_requires_grad();
    const Tensor got = permute(block.forward(permute(xi, {1, 2, 0}), mish(cond)), {2, 0, 1});
    const Tensor r = Tensor::randn(want.shape(), rng, DType::kFloat64);
    sum(want * r).backward();
    sum(got * r).backward();
    const std::vector<double> a = got.detach().to_vector(), b = want.detach().to_vector();
    ASSERT_EQ(a.size(), b.size());
    for (size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], b[i], 1e-12) << i;
    const std::vector<double> ga = xi.grad().to_vector(), gb = xf.grad().to_vector();
    for (size_t i = 0; i < ga.size(); ++i) EXPECT_NEAR(ga[i], gb[i], 1e-12) << i;
  }
}

TEST(ConditionalUnet1D, BiasOnlyFilmAndNoGlobalConditionRun) {
  Rng rng(5);
  ConditionalUnet1DOptions o;
  o.input_dim = 3;
  o.global_cond_dim = 0;
  o.diffusion_step_embed_dim = 8;
  o.down_dims = {8, 16, 16};
  o.kernel_size = 3;
  o.n_groups = 4;
  o.cond_predict_scale = false;
  ConditionalUnet1D unet(o, rng);
  // Bias-only FiLM: the cond Linear has out_channels outputs instead of 2x.
  EXPECT_EQ(unet.find_tensor("mid_modules.0.cond_encoder.1.weight").shape(), (Shape{16, 8}));
  Tensor x = Tensor::randn({2, 8, 3}, rng).set_requires_grad();
  Tensor y = unet.forward(x, Tensor::from_vector({2}, {1.0, 50.0}), Tensor());
  EXPECT_EQ(y.shape(), (Shape{2, 8, 3}));
  sum(y * y).backward();
  EXPECT_TRUE(x.grad().defined());
  for (auto& [name, p] : unet.named_parameters()) EXPECT_TRUE(p.grad().defined()) << name;
}

}  // namespace
}  // namespace efflow::nn
