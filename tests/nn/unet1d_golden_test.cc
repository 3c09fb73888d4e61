// ConditionalUnet1D against PyTorch: tests/golden/nn/unet1d_small.h5 holds the weights of a
// small Diffusion Policy UNet (down_dims [16, 32]) by state_dict name, inputs, the forward
// output and the gradients of an MSE loss w.r.t. the inputs and every parameter, computed by
// PyTorch in float64 (tests/golden/make_nn_fixtures.py). efflow runs in float32 and float64.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "efflow/data/checkpoint_file.h"
#include "efflow/nn/conditional_unet1d.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"

namespace efflow::nn {
namespace {

const std::string kFixture = std::string(EFFLOW_TEST_DATA_DIR) + "/golden/nn/unet1d_small.h5";

// max |a - e| / max |e|: relative to the tensor's scale, so tiny entries do not dominate.
double rel_error(const Tensor& actual, const Tensor& expected) {
  EXPECT_EQ(actual.shape(), expected.shape());
  std::vector<double> a = actual.to_vector(), e = expected.to_vector();
  double err = 0, scale = 0;
  for (size_t i = 0; i < a.size() && i < e.size(); ++i) {
    err = std::max(err, std::abs(a[i] - e[i]));
    scale = std::max(scale, std::abs(e[i]));
  }
  return err / std::max(scale, 1e-30);
}

ConditionalUnet1DOptions fixture_options(const Archive& golden) {
  ConditionalUnet1DOptions o;
  o.input_dim = golden.int_attribute("input_dim");
  o.global_cond_dim = golden.int_attribute("global_cond_dim");
  o.diffusion_step_embed_dim = golden.int_attribute("dsed");
  o.down_dims = {16, 32};  // array attribute "down_dims" in the file
  o.kernel_size = golden.int_attribute("kernel_size");
  o.n_groups = golden.int_attribute("n_groups");
  o.cond_predict_scale = true;
  return o;
}

class UnetGolden : public ::testing::TestWithParam<DType> {};

TEST_P(UnetGolden, ForwardAndBackwardMatchPyTorch) {
  const DType dtype = GetParam();
  const double tolerance = dtype == DType::kFloat64 ? 1e-12 : 1e-4;
  Archive golden = load_archive(kFixture);
  Rng rng(42);
  ConditionalUnet1D unet(fixture_options(golden), rng);
  EXPECT_EQ(unet.parameter_count(), golden.int_attribute("num_parameters"));
  unet.to(dtype);
  read_module(golden, "", unet);  // strict: every PyTorch name must exist here and vice versa

  Tensor sample = golden.get("sample").to(dtype).set_requires_grad();
  Tensor cond = golden.get("global_cond").to(dtype).set_requires_grad();
  Tensor timestep = golden.get("timestep").to(dtype);
  Tensor out = unet.forward(sample, timestep, cond);
  Tensor loss = mse_loss(out, golden.get("target").to(dtype));
  loss.backward();

  double worst_grad = 0;
  const double out_err = rel_error(out, golden.get("output"));
  EXPECT_LE(out_err, tolerance);
  EXPECT_LE(std::abs(loss.item() - golden.get("loss").item()) / golden.get("loss").item(),
            tolerance);
  const double gs = rel_error(sample.grad(), golden.get("grad_sample"));
  const double gc = rel_error(cond.grad(), golden.get("grad_global_cond"));
  EXPECT_LE(gs, tolerance);
  EXPECT_LE(gc, tolerance);
  worst_grad = std::max(gs, gc);
  int64_t checked = 0;
  for (auto& [name, p] : unet.named_parameters()) {
    ASSERT_TRUE(p.grad().defined()) << name;
    const double e = rel_error(p.grad(), golden.get("grads/" + name));
    EXPECT_LE(e, tolerance) << name;
    worst_grad = std::max(worst_grad, e);
    ++checked;
  }
  EXPECT_EQ(checked, static_cast<int64_t>(golden.names_in("grads").size()));
  std::printf("[%s] output rel. error %.2e, worst gradient rel. error %.2e over %lld tensors\n",
              dtype_name(dtype), out_err, worst_grad, static_cast<long long>(checked + 2));
  if (dtype == DType::kFloat32)
    std::printf("[float32] PyTorch's own float32 output rel. error %.2e\n",
                rel_error(golden.get("output_float32"), golden.get("output")));
}

TEST_P(UnetGolden, NoGradForwardEqualsGradForward) {
  const DType dtype = GetParam();
  Archive golden = load_archive(kFixture);
  Rng rng(42);
  ConditionalUnet1D unet(fixture_options(golden), rng);
  unet.to(dtype);
  read_module(golden, "", unet);
  unet.eval();
  Tensor sample = golden.get("sample").to(dtype);
  Tensor cond = golden.get("global_cond").to(dtype);
  Tensor timestep = golden.get("timestep").to(dtype);
  Tensor with_grad = unet.forward(sample, timestep, cond);
  NoGradGuard no_grad;
  Tensor without = unet.forward(sample, timestep, cond);
  EXPECT_FALSE(without.requires_grad());
  EXPECT_EQ(with_grad.to_vector(), without.to_vector());
  // One timestep broadcasts to the batch.
  Tensor one = unet.forward(sample, Tensor::scalar(31.0, dtype), cond);
  Tensor many = unet.forward(sample, Tensor::full({sample.size(0)}, 31.0, dtype), cond);
  // Not bitwise: the embedding MLP then runs on one row instead of B (GEMV vs GEMM order).
  EXPECT_LE(rel_error(one, many), dtype == DType::kFloat64 ? 1e-13 : 1e-5);
}

INSTANTIATE_TEST_SUITE_P(Dtypes, UnetGolden, ::testing::Values(DType::kFloat32, DType::kFloat64),
                         [](const auto& info) { return std::string(dtype_name(info.param)); });

}  // namespace
}  // namespace efflow::nn
