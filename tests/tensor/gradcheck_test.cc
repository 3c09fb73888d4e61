// Gradient checks of every differentiable op of core/tensor/ops.h, in float64 through
// efflow::gradcheck (4-point central differences). Each case asserts a max relative error of
// at most 1e-6 over a non-empty set of entries; inputs are chosen away from kinks, and smooth
// ops assert that no entry was skipped as a kink.
#include "efflow/tensor/gradcheck.h"

#include <gtest/gtest.h>

#include "efflow/tensor/ops.h"
#include "efflow/tensor/tensor.h"

namespace efflow {
namespace {

constexpr DType kF64 = DType::kFloat64;

Tensor leaf(Tensor t) {
  t.set_requires_grad();
  return t;
}
Tensor randn(const Shape& shape, uint64_t seed, double scale = 1.0) {
  Rng rng(seed);
  return leaf(mul_scalar(Tensor::randn(shape, rng, kF64), scale).detach());
}
Tensor uniform(const Shape& shape, double low, double high, uint64_t seed) {
  Rng rng(seed);
  return leaf(Tensor::uniform(shape, low, high, rng, kF64));
}
// Values with |x| in [low, high] and random signs: away from the kink at 0.
Tensor signed_away_from_zero(const Shape& shape, double low, double high, uint64_t seed) {
  Rng rng(seed);
  std::vector<double> v(shape_numel(shape));
  for (double& x : v) x = (rng.uniform() < 0.5 ? -1 : 1) * (low + (high - low) * rng.uniform());
  return leaf(Tensor::from_vector(shape, std::span<const double>(v)));
}

enum class Smoothness { kSmooth, kMayHaveKinks };

void expect_gradients(const GradCheckFunction& f, const std::vector<Tensor>& inputs,
                      Smoothness smoothness = Smoothness::kSmooth) {
  const GradCheckResult r = gradcheck(f, inputs);
  EXPECT_TRUE(r.ok) << r.log;
  EXPECT_GT(r.checked, 0) << r.log;
  EXPECT_LE(r.max_relative_error, 1e-6) << r.log;
  if (smoothness == Smoothness::kSmooth) {
    EXPECT_EQ(r.skipped_kinks, 0) << r.log;
  }
}

using In = const std::vector<Tensor>&;

// ---------------------------------------------------------------- elementwise, binary
TEST(GradCheck, AddBroadcast) {
  expect_gradients([](In x) { return add(x[0], x[1]); }, {randn({3, 4}, 1), randn({4}, 2)});
  expect_gradients([](In x) { return x[0] + x[1]; }, {randn({2, 1, 3}, 3), randn({4, 1}, 4)});
}
TEST(GradCheck, SubBroadcast) {
  expect_gradients([](In x) { return sub(x[0], x[1]); }, {randn({3, 1}, 5), randn({2, 3, 4}, 6)});
}
TEST(GradCheck, MulBroadcast) {
  expect_gradients([](In x) { return mul(x[0], x[1]); }, {randn({2, 3, 4}, 7), randn({3, 1}, 8)});
  expect_gradients([](In x) { return mul(x[0], x[0]); }, {randn({5}, 9)});  // same input twice
}
TEST(GradCheck, Film) {
  expect_gradients([](In x) { return film(x[0], x[1]); },
                   {randn({2, 3, 4}, 60), randn({2, 6}, 61)});
  expect_gradients([](In x) { return film(x[0], x[1]); },
                   {randn({3, 2, 2, 3}, 62), randn({3, 4}, 63)});
}
TEST(GradCheck, FilmBatchInnermost) {  // x [C, T, B], embed [B, 2C]
  expect_gradients([](In x) { return film(x[0], x[1], SequenceLayout::kBatchInnermost); },
                   {randn({3, 4, 2}, 67), randn({2, 6}, 68)});
  expect_gradients([](In x) { return film(x[0], x[1], SequenceLayout::kBatchInnermost); },
                   {randn({2, 1, 5}, 69), randn({5, 4}, 70)});
}
// The fused op is mul + add of the embedding's two halves, broadcast over the positions.
TEST(GradCheck, FilmEqualsScaleTimesXPlusShift) {
  const Tensor x = randn({2, 3, 5}, 64), e = randn({2, 6}, 65);
  const Tensor scale = reshape(slice(e, 1, 0, 3), {2, 3, 1});
  const Tensor shift = reshape(slice(e, 1, 3, 6), {2, 3, 1});
  const std::vector<double> fused = film(x, e).to_vector(), ref = (scale * x + shift).to_vector();
  ASSERT_EQ(fused.size(), ref.size());
  for (size_t i = 0; i < ref.size(); ++i) EXPECT_NEAR(fused[i], ref[i], 1e-12) << i;
  EXPECT_THROW(film(x, randn({2, 5}, 66)), InternalError);
}
TEST(GradCheck, DivBroadcast) {
  expect_gradients([](In x) { return div(x[0], x[1]); },
                   {randn({2, 3}, 10), signed_away_from_zero({3}, 0.5, 2.0, 11)});
  expect_gradients([](In x) { return div(x[0], x[1]); },
                   {randn({4, 1}, 12), signed_away_from_zero({4, 3}, 0.5, 2.0, 13)});
}
TEST(GradCheck, AddScalar) {
  expect_gradients([](In x) { return add_scalar(x[0], 2.5); }, {randn({3, 4}, 14)});
}
TEST(GradCheck, MulScalar) {
  expect_gradients([](In x) { return mul_scalar(x[0], -1.7); }, {randn({3, 4}, 15)});
}
TEST(GradCheck, Pow) {
  expect_gradients([](In x) { return pow(x[0], 2.5); }, {uniform({3, 4}, 0.5, 2.0, 16)});
  expect_gradients([](In x) { return pow(x[0], 3.0); }, {randn({3, 4}, 17)});
  expect_gradients([](In x) { return pow(x[0], -1.5); }, {uniform({6}, 0.5, 2.0, 18)});
}
TEST(GradCheck, Maximum) {
  expect_gradients([](In x) { return maximum(x[0], x[1]); }, {randn({3, 4}, 19), randn({4}, 20)},
                   Smoothness::kMayHaveKinks);
}
TEST(GradCheck, Minimum) {
  expect_gradients([](In x) { return minimum(x[0], x[1]); }, {randn({3, 4}, 21), randn({3, 4}, 22)},
                   Smoothness::kMayHaveKinks);
}

// ---------------------------------------------------------------- elementwise, unary
TEST(GradCheck, Neg) {
  expect_gradients([](In x) { return neg(x[0]); }, {randn({3, 4}, 23)});
}
TEST(GradCheck, Exp) {
  expect_gradients([](In x) { return exp(x[0]); }, {randn({3, 4}, 24)});
}
TEST(GradCheck, Log) {
  expect_gradients([](In x) { return log(x[0]); }, {uniform({3, 4}, 0.2, 3.0, 25)});
}
TEST(GradCheck, Sqrt) {
  expect_gradients([](In x) { return sqrt(x[0]); }, {uniform({3, 4}, 0.2, 3.0, 26)});
}
TEST(GradCheck, Abs) {
  expect_gradients([](In x) { return abs(x[0]); }, {signed_away_from_zero({3, 4}, 0.1, 2, 27)});
}
TEST(GradCheck, Square) {
  expect_gradients([](In x) { return square(x[0]); }, {randn({3, 4}, 28)});
}
TEST(GradCheck, Sin) {
  expect_gradients([](In x) { return sin(x[0]); }, {randn({3, 4}, 29, 2)});
}
TEST(GradCheck, Cos) {
  expect_gradients([](In x) { return cos(x[0]); }, {randn({3, 4}, 30, 2)});
}
TEST(GradCheck, Clamp) {
  // Values in the clamped-off tails and in the middle, none within 0.05 of a bound.
  const Tensor x =
      leaf(Tensor::from_vector({8}, {-2.0, -1.3, -0.9, -0.2, 0.3, 0.7, 1.4, 3.0}, kF64));
  expect_gradients([](In x) { return clamp(x[0], -1.0, 0.8); }, {x});
}
TEST(GradCheck, Relu) {
  expect_gradients([](In x) { return relu(x[0]); }, {signed_away_from_zero({3, 4}, 0.1, 2, 31)});
}
TEST(GradCheck, Mish) {
  expect_gradients([](In x) { return mish(x[0]); }, {randn({4, 5}, 32, 3)});
}
TEST(GradCheck, Silu) {
  expect_gradients([](In x) { return silu(x[0]); }, {randn({4, 5}, 33, 3)});
}
TEST(GradCheck, Tanh) {
  expect_gradients([](In x) { return tanh(x[0]); }, {randn({4, 5}, 34)});
}
TEST(GradCheck, Sigmoid) {
  expect_gradients([](In x) { return sigmoid(x[0]); }, {randn({4, 5}, 35, 3)});
}
TEST(GradCheck, Softplus) {
  // Includes large |x| where the stable formula switches branches.
  expect_gradients([](In x) { return softplus(x[0]); }, {randn({4, 5}, 36, 8)});
}

// ---------------------------------------------------------------- reductions
TEST(GradCheck, SumAll) {
  expect_gradients([](In x) { return sum(x[0]); }, {randn({3, 4}, 37)});
}
TEST(GradCheck, SumAxes) {
  expect_gradients([](In x) { return sum(x[0], {0, 2}); }, {randn({2, 3, 4}, 38)});
  expect_gradients([](In x) { return sum(x[0], {-1}, true); }, {randn({2, 3, 4}, 39)});
  expect_gradients([](In x) { return sum(x[0], {1}); }, {randn({2, 3, 4}, 40)});
}
TEST(GradCheck, Mean) {
  expect_gradients([](In x) { return mean(x[0]); }, {randn({3, 4}, 41)});
  expect_gradients([](In x) { return mean(x[0], {1}, true); }, {randn({2, 3, 4}, 42)});
  expect_gradients([](In x) { return mean(x[0], {0, 2}); }, {randn({2, 3, 4}, 43)});
}
TEST(GradCheck, Max) {
  expect_gradients([](In x) { return max(x[0], 1); }, {randn({2, 5, 3}, 44)});
  expect_gradients([](In x) { return max(x[0], -1, true); }, {randn({4, 6}, 45)});
}
TEST(GradCheck, Softmax) {
  expect_gradients([](In x) { return softmax(x[0], 1); }, {randn({2, 5, 3}, 46)});
  expect_gradients([](In x) { return softmax(x[0], -1); }, {randn({3, 6}, 47)});
}
TEST(GradCheck, LogSoftmax) {
  expect_gradients([](In x) { return log_softmax(x[0], 0); }, {randn({4, 3}, 48)});
  expect_gradients([](In x) { return log_softmax(x[0], -1); }, {randn({2, 3, 5}, 49)});
}
TEST(GradCheck, Logsumexp) {
  expect_gradients([](In x) { return logsumexp(x[0], 1); }, {randn({3, 5, 2}, 50)});
  expect_gradients([](In x) { return logsumexp(x[0], -1, true); }, {randn({4, 6}, 51)});
}

// ---------------------------------------------------------------- linear algebra
TEST(GradCheck, Matmul2d) {
  expect_gradients([](In x) { return matmul(x[0], x[1]); }, {randn({3, 4}, 52), randn({4, 5}, 53)});
}
TEST(GradCheck, Matmul3d) {
  expect_gradients([](In x) { return matmul(x[0], x[1]); },
                   {randn({2, 3, 4}, 54), randn({2, 4, 2}, 55)});
}
TEST(GradCheck, MatmulNdBy2d) {
  expect_gradients([](In x) { return matmul(x[0], x[1]); },
                   {randn({2, 2, 3, 4}, 56), randn({4, 3}, 57)});
}
TEST(GradCheck, Bmm) {
  expect_gradients([](In x) { return bmm(x[0], x[1]); },
                   {randn({3, 2, 4}, 58), randn({3, 4, 3}, 59)});
}
TEST(GradCheck, Linear) {
  expect_gradients([](In x) { return linear(x[0], x[1], x[2]); },
                   {randn({2, 3, 4}, 60), randn({5, 4}, 61), randn({5}, 62)});
  expect_gradients([](In x) { return linear(x[0], x[1], Tensor()); },
                   {randn({3, 4}, 63), randn({2, 4}, 64)});
}

// ---------------------------------------------------------------- shape
TEST(GradCheck, Reshape) {
  expect_gradients([](In x) { return reshape(x[0], {4, -1}); }, {randn({2, 3, 4}, 65)});
}
TEST(GradCheck, Flatten) {
  expect_gradients([](In x) { return flatten(x[0], 1); }, {randn({2, 3, 4}, 66)});
}
TEST(GradCheck, Unsqueeze) {
  expect_gradients([](In x) { return unsqueeze(x[0], 1); }, {randn({3, 4}, 67)});
}
TEST(GradCheck, Squeeze) {
  expect_gradients([](In x) { return squeeze(x[0], -2); }, {randn({3, 1, 4}, 68)});
}
TEST(GradCheck, Permute) {
  expect_gradients([](In x) { return permute(x[0], {2, 0, 1}); }, {randn({2, 3, 4}, 69)});
}
TEST(GradCheck, Transpose) {
  expect_gradients([](In x) { return transpose(x[0], 0, 2); }, {randn({2, 3, 4}, 70)});
}
TEST(GradCheck, Slice) {
  expect_gradients([](In x) { return slice(x[0], 1, 1, 7, 2); }, {randn({2, 8, 3}, 71)});
  expect_gradients([](In x) { return slice(x[0], -1, 0, 100); }, {randn({2, 5}, 72)});
}
TEST(GradCheck, Concat) {
  expect_gradients(
      [](In x) {
        return concat({x[0], x[1], x[0]}, 1);
      },
      {randn({2, 3, 4}, 73), randn({2, 2, 4}, 74)});
}
TEST(GradCheck, Stack) {
  expect_gradients(
      [](In x) {
        return stack({x[0], x[1]}, 1);
      },
      {randn({2, 3}, 75), randn({2, 3}, 76)});
}
TEST(GradCheck, Expand) {
  expect_gradients([](In x) { return expand(x[0], {2, 3, 4}); }, {randn({3, 1}, 77)});
}
TEST(GradCheck, IndexSelectWithRepeats) {
  expect_gradients(
      [](In x) {
        return index_select(x[0], 1, {2, 0, 2, 2, 3});
      },
      {randn({2, 4, 3}, 78)});
}
TEST(GradCheck, Gather) {
  expect_gradients(
      [](In x) {
        return gather(x[0], 1, {0, 2, 2, 1, 0, 0, 1, 1, 2, 2, 0, 1}, {2, 3, 2});
      },
      {randn({2, 3, 2}, 79)});
}
TEST(GradCheck, ToAndClone) {
  expect_gradients([](In x) { return x[0].to(DType::kFloat64); }, {randn({3, 4}, 80)});
  expect_gradients([](In x) { return mul(x[0].clone(), x[0]); }, {randn({3, 4}, 81)});
}

// ---------------------------------------------------------------- convolution and pooling
TEST(GradCheck, Conv1d) {
  struct Variant {
    Shape x, w;
    Conv1dOptions o;
    bool bias;
  };
  for (const Variant& v : {
           Variant{{2, 4, 9}, {3, 4, 3}, {}, true},
           Variant{{2, 4, 9}, {3, 4, 3}, {.stride = 2, .padding = 1}, true},
           Variant{{2, 4, 10}, {2, 4, 3}, {.padding = 2, .dilation = 2}, false},
           Variant{{2, 4, 8}, {6, 2, 5}, {.padding = 2, .groups = 2}, true},
           Variant{
               {1, 6, 7}, {3, 2, 2}, {.stride = 3, .padding = 1, .dilation = 2, .groups = 3}, true},
       }) {
    SCOPED_TRACE(shape_string(v.x) + " * " + shape_string(v.w));
    expect_gradients([o = v.o](In x) { return conv1d(x[0], x[1], x[2], o); },
                     {randn(v.x, 82), randn(v.w, 83), v.bias ? randn({v.w[0]}, 84) : Tensor()});
  }
}
// x [Cin, T, B]: the direct kernels' own layout (groups 1, padding within the kernel's reach).
TEST(GradCheck, Conv1dBatchInnermost) {
  constexpr SequenceLayout kInner = SequenceLayout::kBatchInnermost;
  struct Variant {
    Shape x, w;
    Conv1dOptions o;
    bool bias;
  };
  for (const Variant& v : {
           Variant{{3, 7, 2}, {4, 3, 3}, {.padding = 1, .layout = kInner}, true},
           Variant{{2, 8, 3}, {3, 2, 3}, {.stride = 2, .padding = 1, .layout = kInner}, true},
           Variant{{4, 10, 2}, {2, 4, 3}, {.padding = 2, .dilation = 2, .layout = kInner}, false},
           Variant{{3, 5, 4}, {2, 3, 1}, {.layout = kInner}, true},
       }) {
    SCOPED_TRACE(shape_string(v.x) + " * " + shape_string(v.w));
    expect_gradients([o = v.o](In x) { return conv1d(x[0], x[1], x[2], o); },
                     {randn(v.x, 182), randn(v.w, 183), v.bias ? randn({v.w[0]}, 184) : Tensor()});
  }
}
TEST(GradCheck, ConvTranspose1dBatchInnermost) {
  constexpr SequenceLayout kInner = SequenceLayout::kBatchInnermost;
  expect_gradients(
      [](In x) {
        return conv_transpose1d(x[0], x[1], x[2], {.stride = 2, .padding = 1, .layout = kInner});
      },
      {randn({3, 5, 2}, 185), randn({3, 2, 4}, 186), randn({2}, 187)});
  expect_gradients(
      [](In x) { return conv_transpose1d(x[0], x[1], Tensor(), {.padding = 1, .layout = kInner}); },
      {randn({2, 4, 3}, 188), randn({2, 3, 3}, 189)});
}
TEST(GradCheck, ConvTranspose1d) {
  struct Variant {
    Shape x, w;
    ConvTranspose1dOptions o;
    bool bias;
  };
  for (const Variant& v : {
           Variant{{2, 3, 5}, {3, 2, 4}, {.stride = 2, .padding = 1}, true},
           Variant{{2, 2, 4}, {2, 3, 3}, {.stride = 3, .padding = 1, .output_padding = 2}, false},
           Variant{{1, 4, 5}, {4, 2, 3}, {.padding = 1, .dilation = 2, .groups = 2}, true},
           Variant{{2, 2, 4}, {2, 2, 2}, {.output_padding = 1, .dilation = 3}, true},
       }) {
    SCOPED_TRACE(shape_string(v.x) + " * " + shape_string(v.w));
    const int64_t cout = v.w[1] * v.o.groups;
    expect_gradients([o = v.o](In x) { return conv_transpose1d(x[0], x[1], x[2], o); },
                     {randn(v.x, 85), randn(v.w, 86), v.bias ? randn({cout}, 87) : Tensor()});
  }
}
TEST(GradCheck, Conv2d) {
  struct Variant {
    Shape x, w;
    Conv2dOptions o;
    bool bias;
  };
  for (const Variant& v : {
           Variant{{2, 2, 5, 4}, {3, 2, 3, 3}, {.padding = {1, 1}}, true},
           Variant{{1, 2, 6, 5}, {2, 2, 3, 2}, {.stride = {2, 1}, .padding = {1, 0}}, false},
           Variant{{1, 4, 5, 5},
                   {4, 2, 3, 3},
                   {.stride = {2, 2}, .padding = {1, 1}, .groups = 2},
                   true},
       }) {
    SCOPED_TRACE(shape_string(v.x) + " * " + shape_string(v.w));
    expect_gradients([o = v.o](In x) { return conv2d(x[0], x[1], x[2], o); },
                     {randn(v.x, 88), randn(v.w, 89), v.bias ? randn({v.w[0]}, 90) : Tensor()});
  }
}
TEST(GradCheck, MaxPool2d) {
  expect_gradients(
      [](In x) {
        return max_pool2d(x[0], {.kernel = {3, 3}, .stride = {2, 2}, .padding = {1, 1}});
      },
      {randn({2, 2, 5, 6}, 91)});
  expect_gradients([](In x) { return max_pool2d(x[0], {}); }, {randn({1, 3, 4, 4}, 92)});
}
TEST(GradCheck, AvgPool2d) {
  expect_gradients(
      [](In x) {
        return avg_pool2d(x[0], {.kernel = {3, 2}, .stride = {2, 1}, .padding = {1, 1}});
      },
      {randn({2, 2, 5, 6}, 93)});
}
TEST(GradCheck, AdaptiveAvgPool2d) {
  expect_gradients([](In x) { return adaptive_avg_pool2d(x[0], 3, 2); }, {randn({2, 2, 7, 5}, 94)});
  expect_gradients([](In x) { return adaptive_avg_pool2d(x[0], 4, 4); }, {randn({1, 2, 3, 3}, 95)});
}

// ---------------------------------------------------------------- normalisation and losses
TEST(GradCheck, GroupNorm) {
  expect_gradients([](In x) { return group_norm(x[0], 2, x[1], x[2]); },
                   {randn({2, 4, 5}, 96, 2), randn({4}, 97), randn({4}, 98)});
  expect_gradients([](In x) { return group_norm(x[0], 3, Tensor(), Tensor()); },
                   {randn({2, 6, 2, 3}, 99)});
  expect_gradients([](In x) { return group_norm(x[0], 1, x[1], Tensor(), 1e-3); },
                   {randn({3, 2, 4}, 100), randn({2}, 101)});
}
TEST(GradCheck, GroupNormBatchInnermost) {  // x [C, T, B]
  constexpr SequenceLayout kInner = SequenceLayout::kBatchInnermost;
  expect_gradients([](In x) { return group_norm(x[0], 2, x[1], x[2], 1e-5, kInner); },
                   {randn({4, 5, 3}, 196, 2), randn({4}, 197), randn({4}, 198)});
  expect_gradients([](In x) { return group_norm(x[0], 3, Tensor(), Tensor(), 1e-5, kInner); },
                   {randn({6, 2, 2}, 199)});
  expect_gradients([](In x) { return group_norm(x[0], 1, x[1], Tensor(), 1e-3, kInner); },
                   {randn({2, 4, 3}, 200), randn({2}, 201)});
}
TEST(GradCheck, LayerNorm) {
  expect_gradients([](In x) { return layer_norm(x[0], 1, x[1], x[2]); },
                   {randn({3, 5}, 102, 2), randn({5}, 103), randn({5}, 104)});
  expect_gradients([](In x) { return layer_norm(x[0], 2, x[1], x[2]); },
                   {randn({2, 3, 4}, 105), randn({3, 4}, 106), randn({3, 4}, 107)});
  expect_gradients([](In x) { return layer_norm(x[0], 1, Tensor(), Tensor()); },
                   {randn({4, 6}, 108)});
}
TEST(GradCheck, MseLoss) {
  expect_gradients([](In x) { return mse_loss(x[0], x[1]); },
                   {randn({3, 4}, 109), randn({3, 4}, 110)});
  expect_gradients([](In x) { return mse_loss(x[0], x[1]); },
                   {randn({3, 4}, 111), randn({4}, 112)});
}

// ---------------------------------------------------------------- embeddings
TEST(GradCheck, SinusoidalEmbedding) {
  expect_gradients([](In x) { return sinusoidal_embedding(x[0], 8); },
                   {uniform({4}, 0.0, 20.0, 113)});
}

}  // namespace
}  // namespace efflow
