// Golden tests of core/tensor's kernels against PyTorch 1.13: forward results and the gradients
// of every input for a random upstream gradient, read from tests/golden/tensor/ops.h5 (written
// by tests/golden/make_tensor_fixtures.py). Each case runs in float64 (tolerance 1e-10) and in
// float32 (tolerance 1e-5 relative to the reference's largest magnitude, plus 1e-5 per entry).
#include <H5Cpp.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "efflow/tensor/ops.h"
#include "efflow/tensor/tensor.h"

namespace efflow {
namespace {

const char* kFixture = EFFLOW_TEST_DATA_DIR "/golden/tensor/ops.h5";

Tensor read_dataset(const H5::Group& group, const std::string& name) {
  H5::DataSet ds = group.openDataSet(name);
  H5::DataSpace space = ds.getSpace();
  std::vector<hsize_t> dims(space.getSimpleExtentNdims());
  space.getSimpleExtentDims(dims.data());
  Shape shape(dims.begin(), dims.end());
  std::vector<double> values(shape_numel(shape));
  ds.read(values.data(), H5::PredType::NATIVE_DOUBLE);
  return Tensor::from_vector(shape, std::span<const double>(values));
}

struct Case {
  std::string name;
  std::vector<Tensor> inputs;  // undefined where the fixture has none
  std::vector<Tensor> input_grads;
  Tensor out, gout;
  std::map<std::string, int64_t> attrs;
  int64_t attr(const std::string& key) const {
    auto it = attrs.find(key);
    EXPECT_NE(it, attrs.end()) << name << ": attribute " << key << " missing";
    return it == attrs.end() ? 0 : it->second;
  }
};

std::vector<Case> read_cases(const std::string& op) {
  H5::H5File file(kFixture, H5F_ACC_RDONLY);
  H5::Group op_group = file.openGroup(op);
  std::vector<Case> cases;
  for (hsize_t i = 0; i < op_group.getNumObjs(); ++i) {
    Case c;
    c.name = op + "/" + op_group.getObjnameByIdx(i);
    H5::Group g = op_group.openGroup(op_group.getObjnameByIdx(i));
    for (int k = 0; k < 4; ++k) {
      const std::string in = "in" + std::to_string(k);
      const bool present = g.nameExists(in);
      c.inputs.push_back(present ? read_dataset(g, in) : Tensor());
      c.input_grads.push_back(present ? read_dataset(g, "gin" + std::to_string(k)) : Tensor());
    }
    while (!c.inputs.empty() && !c.inputs.back().defined()) {
      c.inputs.pop_back();
      c.input_grads.pop_back();
    }
    c.out = read_dataset(g, "out");
    c.gout = read_dataset(g, "gout");
    for (int a = 0; a < g.getNumAttrs(); ++a) {
      H5::Attribute attribute = g.openAttribute(static_cast<unsigned>(a));
      int64_t value = 0;
      attribute.read(H5::PredType::NATIVE_INT64, &value);
      c.attrs[attribute.getName()] = value;
    }
    cases.push_back(std::move(c));
  }
  return cases;
}

// Max over entries of |actual - expected| / (atol + rtol * max|expected|): <= 1 passes.
void expect_close(const Tensor& actual, const Tensor& expected, double rtol, double atol,
                  const std::string& what) {
  ASSERT_TRUE(actual.defined()) << what << ": no value";
  ASSERT_EQ(actual.shape(), expected.shape()) << what;
  const std::vector<double> a = actual.to_vector(), e = expected.to_vector();
  double scale = 0;
  for (double v : e) scale = std::max(scale, std::abs(v));
  double worst = 0;
  size_t worst_index = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    const double err = std::abs(a[i] - e[i]) / (atol + rtol * scale);
    if (!(err <= worst)) {
      worst = err;
      worst_index = i;
    }
  }
  EXPECT_LE(worst, 1.0) << what << ": entry " << worst_index << " is " << a[worst_index]
                        << ", PyTorch says " << e[worst_index] << " (max |ref| " << scale << ")";
}

using Op = std::function<Tensor(const std::vector<Tensor>&, const Case&)>;

// Runs every case of `op` in float64 and float32 and compares forward and input gradients.
void check_op(const std::string& op, const Op& run) {
  const std::vector<Case> cases = read_cases(op);
  ASSERT_FALSE(cases.empty()) << "no fixture cases for " << op;
  for (const Case& c : cases) {
    for (DType dtype : {DType::kFloat64, DType::kFloat32}) {
      const bool f64 = dtype == DType::kFloat64;
      const double rtol = f64 ? 1e-10 : 1e-5, atol = f64 ? 1e-12 : 1e-5;
      const std::string what = c.name + " (" + dtype_name(dtype) + ")";
      std::vector<Tensor> inputs;
      for (const Tensor& t : c.inputs) {
        Tensor leaf = t.defined() ? t.to(dtype).detach() : Tensor();
        if (leaf.defined()) leaf.set_requires_grad();
        inputs.push_back(leaf);
      }
      Tensor out = run(inputs, c);
      expect_close(out, c.out, rtol, atol, what + " forward");
      out.backward(c.gout.to(dtype));
      for (size_t k = 0; k < inputs.size(); ++k) {
        if (!inputs[k].defined()) continue;
        expect_close(inputs[k].grad(), c.input_grads[k], rtol, atol,
                     what + " gradient of input " + std::to_string(k));
      }
    }
  }
}

Tensor input(const std::vector<Tensor>& in, size_t k) { return k < in.size() ? in[k] : Tensor(); }

TEST(OpsGolden, Conv1d) {
  check_op("conv1d", [](const std::vector<Tensor>& in, const Case& c) {
    Conv1dOptions o;
    o.stride = c.attr("stride");
    o.padding = c.attr("padding");
    o.dilation = c.attr("dilation");
    o.groups = c.attr("groups");
    return conv1d(in[0], in[1], input(in, 2), o);
  });
}

TEST(OpsGolden, ConvTranspose1d) {
  check_op("conv_transpose1d", [](const std::vector<Tensor>& in, const Case& c) {
    ConvTranspose1dOptions o;
    o.stride = c.attr("stride");
    o.padding = c.attr("padding");
    o.output_padding = c.attr("output_padding");
    o.dilation = c.attr("dilation");
    o.groups = c.attr("groups");
    return conv_transpose1d(in[0], in[1], input(in, 2), o);
  });
}

TEST(OpsGolden, Conv2d) {
  check_op("conv2d", [](const std::vector<Tensor>& in, const Case& c) {
    Conv2dOptions o;
    o.stride = {c.attr("stride_h"), c.attr("stride_w")};
    o.padding = {c.attr("padding_h"), c.attr("padding_w")};
    o.groups = c.attr("groups");
    return conv2d(in[0], in[1], input(in, 2), o);
  });
}

TEST(OpsGolden, GroupNorm) {
  check_op("group_norm", [](const std::vector<Tensor>& in, const Case& c) {
    return group_norm(in[0], c.attr("groups"), input(in, 1), input(in, 2), 1e-5);
  });
}

TEST(OpsGolden, LayerNorm) {
  check_op("layer_norm", [](const std::vector<Tensor>& in, const Case& c) {
    return layer_norm(in[0], c.attr("normalized_dims"), input(in, 1), input(in, 2), 1e-5);
  });
}

TEST(OpsGolden, Mish) {
  check_op("mish", [](const std::vector<Tensor>& in, const Case&) { return mish(in[0]); });
}

Pool2dOptions pool_options(const Case& c) {
  Pool2dOptions o;
  o.kernel = {c.attr("kernel_h"), c.attr("kernel_w")};
  o.stride = {c.attr("stride_h"), c.attr("stride_w")};
  o.padding = {c.attr("padding_h"), c.attr("padding_w")};
  return o;
}

TEST(OpsGolden, MaxPool2d) {
  check_op("max_pool2d", [](const std::vector<Tensor>& in, const Case& c) {
    return max_pool2d(in[0], pool_options(c));
  });
}

TEST(OpsGolden, AvgPool2d) {
  check_op("avg_pool2d", [](const std::vector<Tensor>& in, const Case& c) {
    return avg_pool2d(in[0], pool_options(c));
  });
}

TEST(OpsGolden, AdaptiveAvgPool2d) {
  check_op("adaptive_avg_pool2d", [](const std::vector<Tensor>& in, const Case& c) {
    return adaptive_avg_pool2d(in[0], c.attr("out_h"), c.attr("out_w"));
  });
}

TEST(OpsGolden, MseLoss) {
  check_op("mse_loss",
           [](const std::vector<Tensor>& in, const Case&) { return mse_loss(in[0], in[1]); });
}

TEST(OpsGolden, SinusoidalEmbedding) {
  check_op("sinusoidal_embedding", [](const std::vector<Tensor>& in, const Case& c) {
    return sinusoidal_embedding(in[0], c.attr("dim"));
  });
}

}  // namespace
}  // namespace efflow
