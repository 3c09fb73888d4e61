// Non-gradient behaviour of core/tensor: creation, broadcasting shapes, shape errors,
// grad mode, graph accumulation and depth, detach, dtype conversion, and the convolution paths
// (batch chunking, thread counts) that the gradient checks and golden tests do not reach.
#include "efflow/tensor/tensor.h"

#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <chrono>
#include <functional>
#include <thread>
#include <vector>

#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"
#include "efflow/tensor/product_count.h"
#include "efflow/tensor/threads.h"

namespace efflow {
namespace {

double max_abs_diff(const Tensor& a, const Tensor& b) {
  EXPECT_EQ(a.shape(), b.shape());
  const std::vector<double> x = a.to_vector(), y = b.to_vector();
  double worst = 0;
  for (size_t i = 0; i < x.size(); ++i) worst = std::max(worst, std::abs(x[i] - y[i]));
  return worst;
}

TEST(Tensor, CreationAndMetadata) {
  const Tensor t = Tensor::full({2, 3}, 1.5, DType::kFloat64);
  EXPECT_EQ(t.shape(), (Shape{2, 3}));
  EXPECT_EQ(t.numel(), 6);
  EXPECT_EQ(t.dim(), 2);
  EXPECT_EQ(t.size(-1), 3);
  EXPECT_EQ(t.dtype(), DType::kFloat64);
  EXPECT_DOUBLE_EQ(sum(t).item(), 9.0);
  EXPECT_EQ(Tensor::scalar(2.0).dim(), 0);
  EXPECT_EQ(Tensor::arange(4).to_vector(), (std::vector<double>{0, 1, 2, 3}));
  EXPECT_THROW(Tensor::zeros({1, 1, 1, 1, 1, 1}), InternalError);  // more than 5 dims
  EXPECT_THROW(t.data<float>(), InternalError);                    // dtype mismatch
}

TEST(Tensor, BroadcastShapes) {
  const Tensor a = Tensor::ones({2, 1, 3});
  EXPECT_EQ(add(a, Tensor::ones({4, 1})).shape(), (Shape{2, 4, 3}));
  EXPECT_EQ(mul(a, Tensor::scalar(2.0)).shape(), (Shape{2, 1, 3}));
  EXPECT_EQ(sub(Tensor::ones({3}), a).shape(), (Shape{2, 1, 3}));
  const Tensor b = add(Tensor::from_vector({2, 1}, {1, 2}), Tensor::from_vector({3}, {10, 20, 30}));
  EXPECT_EQ(b.to_vector(), (std::vector<double>{11, 21, 31, 12, 22, 32}));
}

// Broadcasting over several outer dimensions, with short rows and enough of them that the loop
// is split into chunks starting in the middle of the outer index (on 1 and 3 threads): every
// value is checked against its own index arithmetic.
TEST(Tensor, BroadcastCarriesTheOuterIndexAcrossChunks) {
  const int original = num_threads();
  Rng rng(3);
  const Tensor a = Tensor::randn({5, 1, 7, 3}, rng, DType::kFloat64);
  const Tensor b = Tensor::randn({1, 1000, 7, 1}, rng, DType::kFloat64);
  const std::vector<double> va = a.to_vector(), vb = b.to_vector();
  for (int threads : {1, 3}) {
    set_num_threads(threads);
    const std::vector<double> y = mul(a, b).to_vector();
    ASSERT_EQ(y.size(), size_t{5 * 1000 * 7 * 3});
    size_t i = 0, wrong = 0;
    for (int n = 0; n < 5; ++n) {
      for (int c = 0; c < 1000; ++c) {
        for (int t = 0; t < 7; ++t) {
          for (int k = 0; k < 3; ++k, ++i) {
            if (y[i] != va[(n * 7 + t) * 3 + k] * vb[c * 7 + t]) ++wrong;
          }
        }
      }
    }
    EXPECT_EQ(wrong, 0u) << "on " << threads << " threads";
  }
  set_num_threads(original);
}

TEST(Tensor, BadShapesThrow) {
  EXPECT_THROW(add(Tensor::ones({2, 3}), Tensor::ones({4})), InternalError);
  EXPECT_THROW(add(Tensor::ones({2}), Tensor::ones({2}, DType::kFloat64)), InternalError);
  EXPECT_THROW(matmul(Tensor::ones({2, 3}), Tensor::ones({4, 2})), InternalError);
  EXPECT_THROW(reshape(Tensor::ones({2, 3}), {4, 2}), InternalError);
  EXPECT_THROW(sum(Tensor::ones({2, 3}), {2}), InternalError);
  EXPECT_THROW(concat({Tensor::ones({2, 3}), Tensor::ones({3, 3})}, 1), InternalError);
  EXPECT_THROW(index_select(Tensor::ones({2, 3}), 1, {3}), InternalError);
  // conv1d: channel mismatch, kernel longer than the padded input, groups not dividing.
  EXPECT_THROW(conv1d(Tensor::ones({1, 3, 8}), Tensor::ones({2, 4, 3}), Tensor()), InternalError);
  EXPECT_THROW(conv1d(Tensor::ones({1, 2, 2}), Tensor::ones({2, 2, 5}), Tensor()), InternalError);
  EXPECT_THROW(conv1d(Tensor::ones({1, 4, 8}), Tensor::ones({3, 2, 3}), Tensor(), {.groups = 2}),
               InternalError);
  EXPECT_THROW(conv1d(Tensor::ones({1, 2, 8}), Tensor::ones({2, 2, 3}), Tensor::ones({3})),
               InternalError);
  EXPECT_THROW(conv_transpose1d(Tensor::ones({1, 2, 4}), Tensor::ones({3, 2, 3}), Tensor()),
               InternalError);
  EXPECT_THROW(conv_transpose1d(Tensor::ones({1, 2, 4}), Tensor::ones({2, 2, 3}), Tensor(),
                                {.stride = 2, .output_padding = 2}),
               InternalError);
  EXPECT_THROW(conv2d(Tensor::ones({1, 2, 4}), Tensor::ones({2, 2, 3, 3}), Tensor()),
               InternalError);
  EXPECT_THROW(group_norm(Tensor::ones({2, 6, 3}), 4, Tensor(), Tensor()), InternalError);
  EXPECT_THROW(group_norm(Tensor::ones({2, 6, 3}), 3, Tensor::ones({5}), Tensor()), InternalError);
  EXPECT_THROW(layer_norm(Tensor::ones({2, 6}), 1, Tensor::ones({5}), Tensor()), InternalError);
  EXPECT_THROW(max_pool2d(Tensor::ones({1, 2, 2}), {.kernel = {3, 3}}), InternalError);
  EXPECT_THROW(sinusoidal_embedding(Tensor::ones({3}), 7), InternalError);
  EXPECT_THROW(sinusoidal_embedding(Tensor::ones({3, 1}), 8), InternalError);
}

TEST(Tensor, OutputShapes) {
  const Tensor x = Tensor::zeros({2, 4, 16});
  EXPECT_EQ(conv1d(x, Tensor::zeros({8, 4, 5}), Tensor(), {.padding = 2}).shape(),
            (Shape{2, 8, 16}));
  EXPECT_EQ(conv1d(x, Tensor::zeros({4, 4, 3}), Tensor(), {.stride = 2, .padding = 1}).shape(),
            (Shape{2, 4, 8}));
  EXPECT_EQ(conv_transpose1d(Tensor::zeros({2, 4, 8}), Tensor::zeros({4, 4, 4}), Tensor(),
                             {.stride = 2, .padding = 1})
                .shape(),
            (Shape{2, 4, 16}));
  EXPECT_EQ(conv2d(Tensor::zeros({1, 3, 84, 84}), Tensor::zeros({8, 3, 7, 7}), Tensor(),
                   {.stride = {2, 2}, .padding = {3, 3}})
                .shape(),
            (Shape{1, 8, 42, 42}));
  EXPECT_EQ(max_pool2d(Tensor::zeros({1, 8, 42, 42}),
                       {.kernel = {3, 3}, .stride = {2, 2}, .padding = {1, 1}})
                .shape(),
            (Shape{1, 8, 21, 21}));
  EXPECT_EQ(adaptive_avg_pool2d(Tensor::zeros({2, 3, 7, 7}), 1, 1).shape(), (Shape{2, 3, 1, 1}));
  EXPECT_EQ(sinusoidal_embedding(Tensor::zeros({5}), 64).shape(), (Shape{5, 64}));
  // Pools accept [C, H, W] too.
  EXPECT_EQ(avg_pool2d(Tensor::zeros({3, 4, 4}), {}).shape(), (Shape{3, 2, 2}));
}

TEST(Autograd, NoGradModeRecordsNothing) {
  Tensor w = Tensor::ones({3}).set_requires_grad();
  {
    NoGradGuard no_grad;
    EXPECT_FALSE(grad_mode_enabled());
    const Tensor y = mul(w, w);
    EXPECT_FALSE(y.requires_grad());
    EXPECT_TRUE(y.is_leaf());
    const Tensor z = conv1d(Tensor::ones({1, 3, 4}), reshape(w, {1, 3, 1}), Tensor());
    EXPECT_FALSE(z.requires_grad());
    EXPECT_FALSE(group_norm(Tensor::ones({1, 3, 2}), 1, w, w).requires_grad());
  }
  EXPECT_TRUE(grad_mode_enabled());
  EXPECT_TRUE(mul(w, w).requires_grad());
  // Inputs that do not require grad record nothing either.
  EXPECT_FALSE(mul(Tensor::ones({3}), Tensor::ones({3})).requires_grad());
}

TEST(Autograd, DiamondGraphAccumulates) {
  // y = a*x + b*x with a = 2x, b = x^2: dy/dx = 4x + 3x^2 through two paths.
  Tensor x = Tensor::from_vector({2}, {1.5, -2.0}, DType::kFloat64).set_requires_grad();
  const Tensor a = mul_scalar(x, 2.0);
  const Tensor b = square(x);
  const Tensor y = sum(add(mul(a, x), mul(b, x)));
  y.backward();
  const std::vector<double> g = x.grad().to_vector();
  EXPECT_NEAR(g[0], 4 * 1.5 + 3 * 1.5 * 1.5, 1e-12);
  EXPECT_NEAR(g[1], 4 * -2.0 + 3 * 4.0, 1e-12);
  // A second backward adds to the leaf's gradient.
  sum(mul_scalar(x, 3.0)).backward();
  EXPECT_NEAR(x.grad().to_vector()[0], 4 * 1.5 + 3 * 1.5 * 1.5 + 3.0, 1e-12);
  x.zero_grad();
  EXPECT_FALSE(x.grad().defined());
}

// Under a capture the leaves' gradients are held aside (a leaf root included) and added later;
// two captured passes give what two plain passes give.
TEST(Autograd, LeafGradientCaptureHoldsGradientsUntilAdded) {
  Tensor x = Tensor::from_vector({2}, {1.5, -2.0}, DType::kFloat64).set_requires_grad();
  Tensor w = Tensor::from_vector({2}, {0.5, 3.0}, DType::kFloat64).set_requires_grad();
  LeafGradients first, second;
  {
    LeafGradientCapture capture(first);
    sum(mul(square(x), w)).backward();               // d/dx = 2xw, d/dw = x^2
    x.backward(Tensor::ones({2}, DType::kFloat64));  // a leaf as the root
    EXPECT_THROW(LeafGradientCapture again(second), InternalError);
  }
  {
    LeafGradientCapture capture(second);
    sum(mul(x, w)).backward();  // d/dx = w, d/dw = x
  }
  EXPECT_FALSE(x.grad().defined());
  EXPECT_FALSE(w.grad().defined());
  first.add_to_leaves();
  second.add_to_leaves();
  const std::vector<double> gx = x.grad().to_vector(), gw = w.grad().to_vector();
  EXPECT_DOUBLE_EQ(gx[0], 2 * 1.5 * 0.5 + 1 + 0.5);
  EXPECT_DOUBLE_EQ(gx[1], 2 * -2.0 * 3.0 + 1 + 3.0);
  EXPECT_DOUBLE_EQ(gw[0], 1.5 * 1.5 + 1.5);
  EXPECT_DOUBLE_EQ(gw[1], 4.0 - 2.0);
  // Without a capture the gradients go to the leaves again.
  sum(x).backward();
  EXPECT_DOUBLE_EQ(x.grad().to_vector()[0], gx[0] + 1);
}

TEST(Autograd, DeepChainDoesNotOverflowTheStack) {
  Tensor x = Tensor::scalar(0.5, DType::kFloat64).set_requires_grad();
  Tensor y = x;
  for (int i = 0; i < 100000; ++i) y = add_scalar(y, 1e-3);
  y = mul_scalar(y, 2.0);
  y.backward();
  EXPECT_DOUBLE_EQ(x.grad().item(), 2.0);
  EXPECT_NEAR(y.item(), 2 * (0.5 + 100.0), 1e-6);
}

TEST(Autograd, DetachCutsTheGraph) {
  Tensor x = Tensor::from_vector({3}, {1, 2, 3}, DType::kFloat64).set_requires_grad();
  const Tensor y = mul(x, x);
  const Tensor d = y.detach();
  EXPECT_FALSE(d.requires_grad());
  EXPECT_TRUE(d.shares_storage_with(y));
  const Tensor z = sum(add(mul(d, x), y));  // d is a constant: dz/dx = d + 2x = x^2 + 2x
  z.backward();
  EXPECT_EQ(x.grad().to_vector(), (std::vector<double>{3, 8, 15}));
}

TEST(Autograd, ToConvertsGradientsBack) {
  Tensor x = Tensor::from_vector({2}, {1, 2}, DType::kFloat64).set_requires_grad();
  const Tensor y = x.to(DType::kFloat32);
  EXPECT_EQ(y.dtype(), DType::kFloat32);
  sum(mul_scalar(y, 3.0)).backward();
  EXPECT_EQ(x.grad().dtype(), DType::kFloat64);
  EXPECT_EQ(x.grad().to_vector(), (std::vector<double>{3, 3}));
}

TEST(Autograd, BackwardNeedsScalarOrSeed) {
  Tensor x = Tensor::ones({3}).set_requires_grad();
  EXPECT_THROW(mul(x, x).backward(), InternalError);
  EXPECT_THROW(Tensor::ones({3}).backward(), InternalError);
}

// Runs conv2d on the whole batch and sample by sample (a single sample's result is already in
// the output layout); forward and all gradients must agree. The batch is unfolded with the
// batch innermost, in chunks: one of the nine 40x40 images, three (11 + 11 + 8) of the
// 10x10 ones with 400 channels.
TEST(Convolution, BatchMatchesSingleSamples) {
  struct Variant {
    Shape x, w;
  };
  for (const Variant& v :
       {Variant{{9, 16, 40, 40}, {4, 8, 3, 3}}, Variant{{30, 400, 10, 10}, {4, 200, 3, 3}}}) {
    SCOPED_TRACE(shape_string(v.x));
    Rng rng(7);
    const Tensor x = Tensor::randn(v.x, rng, DType::kFloat64);
    const Tensor w = Tensor::randn(v.w, rng, DType::kFloat64);
    const Tensor b = Tensor::randn({v.w[0]}, rng, DType::kFloat64);
    const Conv2dOptions o{.stride = {1, 1}, .padding = {1, 1}, .groups = 2};
    auto run = [&](const Tensor& xs, Tensor& gx, Tensor& gw, Tensor& gb) {
      Tensor xl = xs.detach().clone().set_requires_grad();
      Tensor wl = w.detach().clone().set_requires_grad();
      Tensor bl = b.detach().clone().set_requires_grad();
      Tensor y = conv2d(xl, wl, bl, o);
      sum(mul(y, y)).backward();
      gx = xl.grad();
      gw = wl.grad();
      gb = bl.grad();
      return y.detach();
    };
    Tensor gx, gw, gb;
    const Tensor y = run(x, gx, gw, gb);
    Tensor gw_sum = Tensor::zeros(w.shape(), DType::kFloat64);
    Tensor gb_sum = Tensor::zeros(b.shape(), DType::kFloat64);
    for (int64_t i = 0; i < v.x[0]; ++i) {
      Tensor gxi, gwi, gbi;
      const Tensor yi = run(slice(x, 0, i, i + 1), gxi, gwi, gbi);
      EXPECT_LT(max_abs_diff(yi, slice(y, 0, i, i + 1)), 1e-10);
      EXPECT_LT(max_abs_diff(gxi, slice(gx, 0, i, i + 1)), 1e-9);
      gw_sum = add(gw_sum, gwi);
      gb_sum = add(gb_sum, gbi);
    }
    EXPECT_LT(max_abs_diff(gw_sum, gw), 1e-7 * std::max(1.0, sum(abs(gw)).item()));
    EXPECT_LT(max_abs_diff(gb_sum, gb), 1e-8 * std::max(1.0, sum(abs(gb)).item()));
  }
}

// The direct kernels of conv1d (direct_conv.h) against the convolution's definition,
// summed naively in double: forward, input, weight and bias gradients, in float and double, on
// shapes whose columns (batch x length) and rows (channels) leave partial register tiles, with
// padding from none to the most the direct path takes, dilation, strides 2 and 3 (the
// down-sampling), and 1-tap kernels.
TEST(Convolution, DirectKernelsMatchTheDefinition) {
  struct Variant {
    int64_t batch, cin, cout, length, taps, padding, dilation, stride = 1;
  };
  const int original = num_threads();
  for (const DType dtype : {DType::kFloat32, DType::kFloat64}) {
    for (const Variant& v : {Variant{1, 1, 1, 5, 1, 0, 1}, Variant{3, 5, 7, 13, 3, 1, 1},
                             Variant{37, 16, 17, 16, 5, 2, 1}, Variant{2, 9, 9, 11, 3, 4, 2},
                             Variant{5, 3, 33, 6, 5, 0, 1}, Variant{64, 32, 16, 8, 5, 4, 1},
                             Variant{37, 16, 16, 16, 3, 1, 1, 2}, Variant{3, 5, 7, 13, 3, 1, 2, 3},
                             Variant{40, 8, 9, 8, 4, 3, 1, 2}}) {
      SCOPED_TRACE(std::to_string(v.batch) + "x" + std::to_string(v.cin) + "x" +
                   std::to_string(v.length) + " -> " + std::to_string(v.cout) + ", K " +
                   std::to_string(v.taps) + ", padding " + std::to_string(v.padding) +
                   ", dilation " + std::to_string(v.dilation) + ", stride " +
                   std::to_string(v.stride) + ", " + dtype_name(dtype));
      Rng rng(11);
      const Tensor x = Tensor::randn({v.batch, v.cin, v.length}, rng, dtype);
      const Tensor w = Tensor::randn({v.cout, v.cin, v.taps}, rng, dtype);
      const Tensor b = Tensor::randn({v.cout}, rng, dtype);
      const int64_t out_len =
          (v.length + 2 * v.padding - v.dilation * (v.taps - 1) - 1) / v.stride + 1;
      const Tensor r = Tensor::randn({v.batch, v.cout, out_len}, rng, dtype);
      // The definition: y[n][o][t] = b[o] + sum_{c,k} w[o][c][k] x[n][c][t s + k d - p].
      const std::vector<double> xs = x.to_vector(), ws = w.to_vector(), bs = b.to_vector(),
                                rs = r.to_vector();
      std::vector<double> y(v.batch * v.cout * out_len), gx(xs.size(), 0.0), gw(ws.size(), 0.0),
          gb(v.cout, 0.0);
      for (int64_t n = 0; n < v.batch; ++n) {
        for (int64_t o = 0; o < v.cout; ++o) {
          for (int64_t t = 0; t < out_len; ++t) {
            const int64_t yi = (n * v.cout + o) * out_len + t;
            double acc = bs[o];
            for (int64_t c = 0; c < v.cin; ++c) {
              for (int64_t k = 0; k < v.taps; ++k) {
                const int64_t s = t * v.stride + k * v.dilation - v.padding;
                if (s < 0 || s >= v.length) continue;
                const int64_t xi = (n * v.cin + c) * v.length + s;
                const int64_t wi = (o * v.cin + c) * v.taps + k;
                acc += ws[wi] * xs[xi];
                gx[xi] += ws[wi] * rs[yi];  // the loss is sum(y * r), so dL/dy = r
                gw[wi] += xs[xi] * rs[yi];
              }
            }
            y[yi] = acc;
            gb[o] += rs[yi];
          }
        }
      }
      const double tol = dtype == DType::kFloat32 ? 2e-4 : 1e-11;
      auto expect_near_all = [&](const std::vector<double>& got, const std::vector<double>& want,
                                 const char* what) {
        ASSERT_EQ(got.size(), want.size()) << what;
        double scale = 1;
        for (double e : want) scale = std::max(scale, std::abs(e));
        double worst = 0;
        for (size_t i = 0; i < got.size(); ++i) worst = std::max(worst, std::abs(got[i] - want[i]));
        EXPECT_LT(worst, tol * scale) << what;
      };
      for (int threads : {1, 2}) {
        for (const SequenceLayout layout :
             {SequenceLayout::kBatchFirst, SequenceLayout::kBatchInnermost}) {
          SCOPED_TRACE(std::to_string(threads) + " threads, layout " +
                       std::to_string(static_cast<int>(layout)));
          set_num_threads(threads);
          Tensor xl = x.detach().clone().set_requires_grad();
          Tensor wl = w.detach().clone().set_requires_grad();
          Tensor bl = b.detach().clone().set_requires_grad();
          const Conv1dOptions options{
              .stride = v.stride, .padding = v.padding, .dilation = v.dilation, .layout = layout};
          // Batch innermost, the op sees [C, T, B] and its result is moved back to compare.
          const bool inner = layout == SequenceLayout::kBatchInnermost;
          const Tensor out =
              inner ? permute(conv1d(permute(xl, {1, 2, 0}), wl, bl, options), {2, 0, 1})
                    : conv1d(xl, wl, bl, options);
          sum(mul(out, r)).backward();
          expect_near_all(out.detach().to_vector(), y, "output");
          expect_near_all(xl.grad().to_vector(), gx, "input gradient");
          expect_near_all(wl.grad().to_vector(), gw, "weight gradient");
          expect_near_all(bl.grad().to_vector(), gb, "bias gradient");
        }
      }
    }
  }
  set_num_threads(original);
}

// The batch-innermost forms of conv_transpose1d, group_norm and film ([C, T, B]) give the
// values and gradients of their batch-first forms, on 1 and 2 threads.
TEST(SequenceLayout, BatchInnermostOpsEqualTheirBatchFirstForms) {
  constexpr SequenceLayout kInner = SequenceLayout::kBatchInnermost;
  using Op = std::function<Tensor(const std::vector<Tensor>&, SequenceLayout)>;
  struct Case {
    const char* name;
    std::vector<Shape> shapes;  // inputs; the first is x [B, C, T]
    Op op;
  };
  const std::vector<Case> cases = {
      {"conv_transpose1d stride 2",
       {{40, 16, 4}, {16, 16, 4}, {16}},
       [](const std::vector<Tensor>& in, SequenceLayout l) {
         return conv_transpose1d(in[0], in[1], in[2], {.stride = 2, .padding = 1, .layout = l});
       }},
      {"conv_transpose1d stride 1",
       {{3, 5, 7}, {5, 4, 3}, {4}},
       [](const std::vector<Tensor>& in, SequenceLayout l) {
         return conv_transpose1d(in[0], in[1], in[2], {.padding = 2, .layout = l});
       }},
      {"group_norm affine",
       {{40, 32, 8}, {32}, {32}},
       [](const std::vector<Tensor>& in, SequenceLayout l) {
         return group_norm(in[0], 8, in[1], in[2], 1e-5, l);
       }},
      {"group_norm plain",
       {{5, 6, 3}},
       [](const std::vector<Tensor>& in, SequenceLayout l) {
         return group_norm(in[0], 3, Tensor(), Tensor(), 1e-5, l);
       }},
      {"film",
       {{40, 16, 16}, {40, 32}},
       [](const std::vector<Tensor>& in, SequenceLayout l) { return film(in[0], in[1], l); }},
  };
  const int original = num_threads();
  for (const DType dtype : {DType::kFloat32, DType::kFloat64}) {
    const double tol = dtype == DType::kFloat32 ? 2e-5 : 1e-12;
    for (const Case& c : cases) {
      SCOPED_TRACE(std::string(c.name) + ", " + dtype_name(dtype));
      Rng rng(21);
      std::vector<Tensor> inputs;
      for (const Shape& shape : c.shapes) inputs.push_back(Tensor::randn(shape, rng, dtype));
      std::vector<std::vector<double>> reference;
      for (int threads : {1, 2}) {
        set_num_threads(threads);
        for (const SequenceLayout layout : {SequenceLayout::kBatchFirst, kInner}) {
          std::vector<Tensor> leaves;
          for (const Tensor& t : inputs) leaves.push_back(t.detach().clone().set_requires_grad());
          std::vector<Tensor> args = leaves;
          if (layout == kInner) args[0] = permute(leaves[0], {1, 2, 0});
          Tensor out = c.op(args, layout);
          if (layout == kInner) out = permute(out, {2, 0, 1});
          Rng seed_rng(5);
          const Tensor r = Tensor::randn(out.shape(), seed_rng, dtype);
          sum(mul(out, r)).backward();
          std::vector<std::vector<double>> got = {out.detach().to_vector()};
          for (const Tensor& l : leaves) got.push_back(l.grad().to_vector());
          if (reference.empty()) {
            reference = got;
            continue;
          }
          ASSERT_EQ(got.size(), reference.size());
          for (size_t k = 0; k < got.size(); ++k) {
            ASSERT_EQ(got[k].size(), reference[k].size());
            double scale = 1, worst = 0;
            for (double e : reference[k]) scale = std::max(scale, std::abs(e));
            for (size_t i = 0; i < got[k].size(); ++i)
              worst = std::max(worst, std::abs(got[k][i] - reference[k][i]));
            EXPECT_LT(worst, tol * scale)
                << (k == 0 ? "output" : "gradient of input ") << k << ", " << threads
                << " threads, layout " << static_cast<int>(layout);
          }
        }
      }
    }
  }
  set_num_threads(original);
}

// The kernels' results do not depend on the thread count, bit for bit (GEMMs by fixed row
// blocks, the direct convolution kernels by fixed tiles, GroupNorm's sums by blocks of the sizes
// alone).
TEST(Convolution, ThreadCountDoesNotChangeResults) {
  Rng rng(8);
  const Tensor x = Tensor::randn({16, 64, 16}, rng);
  const Tensor w = Tensor::randn({64, 64, 5}, rng);
  const Tensor gamma = Tensor::randn({64}, rng);
  const Tensor embed = Tensor::randn({16, 128}, rng);
  auto run = [&](int threads) {
    set_num_threads(threads);
    Tensor xl = x.detach().clone().set_requires_grad();
    Tensor wl = w.detach().clone().set_requires_grad();
    Tensor gl = gamma.detach().clone().set_requires_grad();
    Tensor y = group_norm(conv1d(xl, wl, Tensor(), {.padding = 2}), 8, gl, Tensor());
    // The same in the UNet's batch-innermost layout, FiLM after the norm.
    constexpr SequenceLayout kInner = SequenceLayout::kBatchInnermost;
    Tensor el = embed.detach().clone().set_requires_grad();
    Tensor yi =
        group_norm(conv1d(permute(xl, {1, 2, 0}), wl, Tensor(), {.padding = 2, .layout = kInner}),
                   8, gl, Tensor(), 1e-5, kInner);
    yi = film(yi, el, kInner);
    (sum(mul(y, y)) + sum(mul(yi, yi))).backward();
    return std::vector<std::vector<double>>{y.detach().to_vector(), yi.detach().to_vector(),
                                            xl.grad().to_vector(),  el.grad().to_vector(),
                                            wl.grad().to_vector(),  gl.grad().to_vector()};
  };
  const int original = num_threads();
  const auto one = run(1);
  const auto two = run(2);
  const auto three = run(3);
  set_num_threads(original);
  EXPECT_EQ(one, two);
  EXPECT_EQ(one, three);
}

// The pool behind parallel_for and parallel_tasks (threads.h): every index exactly once, from
// several threads at once, tasks that really run concurrently, the first exception rethrown,
// loops inside a task serial, and callers on other threads served (inline when it is busy).
TEST(Threads, ParallelLoopsCoverEveryIndexOnceAndPropagateErrors) {
  const int original = num_threads();
  set_num_threads(4);
  for (int64_t n : {1, 7, 1000, 100003}) {
    std::vector<std::atomic<int>> hits(static_cast<size_t>(n));
    parallel_for(n, 10, [&](int64_t begin, int64_t end) {
      EXPECT_LE(begin, end);
      for (int64_t i = begin; i < end; ++i) hits[i].fetch_add(1);
    });
    for (int64_t i = 0; i < n; ++i) ASSERT_EQ(hits[i].load(), 1) << "n " << n << " index " << i;
  }
  // Two tasks that each wait for the other to start: both see it only if they run at once (run
  // one after the other, the first gives up at its deadline).
  std::atomic<int> started{0}, saw_both{0};
  parallel_tasks(2, 2, [&](int64_t) {
    started.fetch_add(1);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (started.load() < 2 && std::chrono::steady_clock::now() < deadline) {
      std::this_thread::yield();
    }
    if (started.load() == 2) saw_both.fetch_add(1);
  });
  EXPECT_EQ(saw_both.load(), 2);
  // A loop inside a task runs on the task's thread.
  parallel_tasks(3, 2, [&](int64_t) {
    const std::thread::id self = std::this_thread::get_id();
    parallel_for(1000, 1, [&](int64_t, int64_t) { EXPECT_EQ(std::this_thread::get_id(), self); });
  });
  EXPECT_THROW(parallel_tasks(8, 3,
                              [](int64_t i) {
                                if (i == 5) throw UserError("task 5");
                              }),
               UserError);
  // Four outside threads using the pool at once: each gets its loop done.
  std::vector<std::thread> callers;
  std::atomic<int64_t> total{0};
  for (int c = 0; c < 4; ++c) {
    callers.emplace_back([&] {
      for (int round = 0; round < 50; ++round) {
        parallel_for(4096, 64, [&](int64_t begin, int64_t end) { total.fetch_add(end - begin); });
      }
    });
  }
  for (std::thread& t : callers) t.join();
  EXPECT_EQ(total.load(), 4 * 50 * 4096);
  set_num_threads(original);
}

// Products split over the pool by row blocks of 48 (parallel_gemm.h) equal the single-threaded
// ones bit for bit, forward and backward, in float and double: results do not depend on the
// thread count.
TEST(Threads, SplitProductsEqualTheWholeOneBitForBit) {
  const int original = num_threads();
  for (DType dtype : {DType::kFloat32, DType::kFloat64}) {
    for (const auto& [rows, inner, cols] :
         std::vector<std::array<int64_t, 3>>{{256, 256, 256}, {1000, 67, 129}, {301, 512, 40}}) {
      Rng rng(5);
      const Tensor a = Tensor::randn({rows, inner}, rng, dtype);
      const Tensor w = Tensor::randn({cols, inner}, rng, dtype);
      auto run = [&](int threads) {
        set_num_threads(threads);
        Tensor x = a.detach().clone().set_requires_grad();
        Tensor weight = w.detach().clone().set_requires_grad();
        const Tensor y = linear(x, weight, Tensor());
        const Tensor z = matmul(y, weight);
        sum(mul(z, z)).backward();
        return std::vector<Tensor>{y.detach(), z.detach(), x.grad(), weight.grad()};
      };
      const std::vector<Tensor> one = run(1), four = run(4);
      for (size_t i = 0; i < one.size(); ++i) {
        ASSERT_EQ(one[i].shape(), four[i].shape());
        EXPECT_EQ(one[i].to_vector(), four[i].to_vector())
            << "output " << i << " of " << rows << "x" << inner << "x" << cols;
      }
    }
  }
  set_num_threads(original);
}

}  // namespace
}  // namespace efflow

namespace efflow {
namespace {

// The multiply-add count behind policy_bench's GFLOP/s: each product adds m x k x n once,
// however it is split over threads; a convolution adds its GEMM's Cout x Cin*K x B*T', and its
// backward the two gradient products of the same size.
TEST(ProductCount, EveryProductAddsItsMultiplyAddsOnce) {
  Rng rng(3);
  const int threads_before = num_threads();
  for (int threads : {1, 2}) {
    set_num_threads(threads);
    const Tensor a = Tensor::randn({300, 200}, rng), b = Tensor::randn({200, 100}, rng);
    int64_t before = executed_multiply_adds();
    matmul(a, b);
    EXPECT_EQ(executed_multiply_adds() - before, 300 * 200 * 100) << threads << " threads";

    before = executed_multiply_adds();
    bmm(Tensor::randn({4, 3, 5}, rng), Tensor::randn({4, 5, 6}, rng));
    EXPECT_EQ(executed_multiply_adds() - before, 4 * 3 * 5 * 6);

    Tensor x = Tensor::randn({2, 3, 16}, rng), w = Tensor::randn({8, 3, 5}, rng);
    x.set_requires_grad();
    w.set_requires_grad();
    Conv1dOptions same;
    same.padding = 2;
    before = executed_multiply_adds();
    const Tensor y = conv1d(x, w, Tensor(), same);
    const int64_t forward = executed_multiply_adds() - before;
    EXPECT_EQ(forward, 8 * (3 * 5) * (2 * 16));
    sum(y).backward();
    EXPECT_EQ(executed_multiply_adds() - before, 3 * forward);
  }
  set_num_threads(threads_before);
}

}  // namespace
}  // namespace efflow
