#include "efflow/nn/module.h"

#include <gtest/gtest.h>

#include "efflow/nn/activation.h"
#include "efflow/nn/conditional_unet1d.h"
#include "efflow/nn/linear.h"
#include "efflow/nn/sequential.h"
#include "efflow/tensor/ops.h"

namespace efflow::nn {
namespace {

class TwoLayer : public UnaryModule {
 public:
  explicit TwoLayer(Rng& rng) {
    scale_ = register_parameter("scale", Tensor::ones({3}));
    register_buffer("count", Tensor::zeros({1}));
    net_ = register_module("net", std::make_shared<Sequential>());
    net_->push_back(std::make_shared<Linear>(4, 3, rng));
    net_->push_back(std::make_shared<Mish>());
    net_->push_back(std::make_shared<Linear>(3, 3, rng, /*bias=*/false));
  }
  std::string type_name() const override { return "TwoLayer"; }
  Tensor forward(const Tensor& x) const override { return net_->forward(x) * scale_; }
  std::shared_ptr<Sequential> net_;
  Tensor scale_;
};

TEST(Module, NamesFollowRegistrationOrderAndNesting) {
  Rng rng(1);
  TwoLayer m(rng);
  std::vector<std::string> names;
  for (auto& [name, _] : m.named_parameters()) names.push_back(name);
  EXPECT_EQ(names,
            (std::vector<std::string>{"scale", "net.0.weight", "net.0.bias", "net.2.weight"}));
  ASSERT_EQ(m.named_buffers().size(), 1u);
  EXPECT_EQ(m.named_buffers()[0].first, "count");
  EXPECT_EQ(m.state_dict().size(), 5u);
  EXPECT_EQ(m.parameter_count(), 3 + 12 + 3 + 9);
  for (auto& p : m.parameters()) EXPECT_TRUE(p.requires_grad());
  EXPECT_FALSE(m.named_buffers()[0].second.requires_grad());
  EXPECT_EQ(m.find_tensor("net.0.bias").shape(), (Shape{3}));
  EXPECT_THROW(m.find_tensor("net.1.weight"), UserError);
}

TEST(Module, RegisteredTensorsShareStorageWithTheLayer) {
  Rng rng(2);
  TwoLayer m(rng);
  Tensor registered = m.find_tensor("scale");
  registered.fill_(2.0);
  EXPECT_EQ(m.scale_.to_vector(), (std::vector<double>{2, 2, 2}));
}

TEST(Module, TrainEvalPropagatesToChildren) {
  Rng rng(3);
  TwoLayer m(rng);
  EXPECT_TRUE(m.is_training());
  m.eval();
  EXPECT_FALSE(m.is_training());
  EXPECT_FALSE((*m.net_)[0]->is_training());
  m.train();
  EXPECT_TRUE((*m.net_)[2]->is_training());
}

TEST(Module, ZeroGradDropsGradients) {
  Rng rng(4);
  TwoLayer m(rng);
  Tensor y = sum(m.forward(Tensor::randn({2, 4}, rng)));
  y.backward();
  for (auto& p : m.parameters()) EXPECT_TRUE(p.grad().defined());
  m.zero_grad();
  for (auto& p : m.parameters()) EXPECT_FALSE(p.grad().defined());
}

TEST(Module, ToFloat64ConvertsEveryHandle) {
  Rng rng(5);
  TwoLayer m(rng);
  Tensor x = Tensor::randn({2, 4}, rng);
  std::vector<double> y32 = m.forward(x).to_vector();
  m.to(DType::kFloat64);
  for (auto& [_, t] : m.state_dict()) EXPECT_EQ(t.dtype(), DType::kFloat64);
  EXPECT_EQ(m.scale_.dtype(), DType::kFloat64);
  Tensor y64 = m.forward(x.to(DType::kFloat64));
  ASSERT_EQ(y64.dtype(), DType::kFloat64);
  std::vector<double> v = y64.to_vector();
  for (size_t i = 0; i < v.size(); ++i) EXPECT_NEAR(v[i], y32[i], 1e-5);
  EXPECT_TRUE(m.find_tensor("net.0.weight").requires_grad());
}

TEST(Module, DuplicateNamesAreRejected) {
  class Bad : public Module {
   public:
    Bad() {
      register_parameter("w", Tensor::zeros({1}));
      register_buffer("w", Tensor::zeros({1}));
    }
    std::string type_name() const override { return "Bad"; }
  };
  EXPECT_THROW(Bad(), InternalError);
}

// Diffusion Policy's reference configuration; PyTorch counts 4,550,538 parameters
// (tests/golden/make_nn_fixtures.py asserts the same number on the Python side).
TEST(ConditionalUnet1D, ReferenceConfigurationHasPyTorchsParameterCount) {
  Rng rng(6);
  ConditionalUnet1DOptions o;
  o.input_dim = 10;
  o.global_cond_dim = 128;
  o.diffusion_step_embed_dim = 64;
  o.down_dims = {64, 128, 256};
  o.kernel_size = 5;
  o.n_groups = 8;
  ConditionalUnet1D unet(o, rng);
  EXPECT_EQ(unet.parameter_count(), 4550538);
  auto names = unet.named_parameters();
  EXPECT_EQ(names.front().first, "mid_modules.0.blocks.0.block.0.weight");
  EXPECT_EQ(names.back().first, "final_conv.1.bias");
  EXPECT_NO_THROW(unet.find_tensor("down_modules.1.2.conv.weight"));
  EXPECT_NO_THROW(unet.find_tensor("up_modules.1.2.conv.weight"));
  EXPECT_NO_THROW(unet.find_tensor("up_modules.0.0.residual_conv.weight"));
  EXPECT_NO_THROW(unet.find_tensor("diffusion_step_encoder.3.weight"));
  EXPECT_THROW(unet.find_tensor("down_modules.2.2.conv.weight"), UserError);  // last: Identity
}

TEST(ConditionalUnet1D, BadOptionsAreUserErrors) {
  Rng rng(7);
  ConditionalUnet1DOptions o;
  o.down_dims = {60, 128};
  EXPECT_THROW(ConditionalUnet1D(o, rng), UserError);
  o.down_dims = {64, 128};
  o.kernel_size = 4;
  EXPECT_THROW(ConditionalUnet1D(o, rng), UserError);
}

}  // namespace
}  // namespace efflow::nn
