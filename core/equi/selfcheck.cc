#include "efflow/equi/selfcheck.h"

#include <cstdio>

#include "efflow/equi/check.h"
#include "efflow/equi/conv2d.h"
#include "efflow/equi/equi_linear.h"
#include "efflow/equi/nonlinearity.h"
#include "efflow/equi/normalization.h"
#include "efflow/equi/pooling.h"
#include "efflow/equi/resnet.h"
#include "efflow/equi/unet1d.h"

namespace efflow::equi {

namespace {

constexpr double kExactBound = 1e-5;     // float32, state fields and quarter turns
constexpr double k45DegreeBound = 0.02;  // one C8 conv pair, smooth centre-masked inputs

EquivarianceReport report(std::string name, std::string elements, const EquivarianceResult& r,
                          double bound) {
  EquivarianceReport out;
  out.name = std::move(name);
  out.elements = std::move(elements);
  out.max_relative_error = r.max_relative_error;
  out.bound = bound;
  out.passed = r.max_relative_error <= bound;
  return out;
}

}  // namespace

std::vector<EquivarianceReport> equivariance_selfcheck() {
  std::vector<EquivarianceReport> reports;
  for (int n : {4, 8}) {
    const CyclicGroup group(n);
    const std::string c = group.name() + " ";
    Rng rng(1000 + n);
    const ActionFieldLayout layout = ActionFieldLayout::robot_pose_action(group);
    const FieldType hidden = FieldType::regular(group, 8);

    // State fields: lift -> ReLU -> GroupNorm -> project, and group pooling.
    EquiLinear lift(layout.type, hidden, rng);
    PointwiseNonlinearity relu(hidden, PointwiseNonlinearity::Function::kReLU);
    EquiGroupNorm norm(hidden, 4);
    EquiLinear project(hidden, layout.type, rng);
    GroupPooling pool(hidden, GroupPooling::Reduction::kMax);
    GeometricTensor state(Tensor::randn({4, 5, layout.type.size()}, rng), layout.type);
    reports.push_back(report(c + "EquiLinear+ReLU+GroupNorm+EquiLinear [B,T,C]", "all",
                             check_equivariance(
                                 [&](const std::vector<GeometricTensor>& x) {
                                   return project.forward(
                                       norm.forward(relu.forward(lift.forward(x[0]))));
                                 },
                                 {state}),
                             kExactBound));
    reports.push_back(report(c + "GroupPooling (max) after lift", "all",
                             check_equivariance(
                                 [&](const std::vector<GeometricTensor>& x) {
                                   return pool.forward(relu.forward(lift.forward(x[0])));
                                 },
                                 {state}),
                             kExactBound));

    // The equivariant UNet, small.
    EquiConditionalUnet1DOptions options;
    options.group_order = n;
    options.action_embed_fields = 8;
    options.cond_fields = 4;
    options.diffusion_step_embed_dim = 16;
    options.down_dims = {16, 32};
    EquiConditionalUnet1D unet(options, layout, rng);
    GeometricTensor sample(Tensor::randn({2, 8, 10}, rng), layout.type);
    GeometricTensor cond(Tensor::randn({2, 4 * n}, rng), unet.condition_type());
    const Tensor t = Tensor::from_vector({2}, {5.0, 60.0});
    reports.push_back(report(
        c + "EquiConditionalUnet1D [16,32]", "all",
        check_equivariance(
            [&](const std::vector<GeometricTensor>& x) { return unet.forward(x[0], t, &x[1]); },
            {sample, cond}),
        kExactBound));

    // Images: trivial -> regular 5x5 lift, ReLU, regular -> regular 3x3.
    const FieldType image_in = FieldType::trivial(group, 2);
    const FieldType image_hidden = FieldType::regular(group, 3);
    EquiConv2d conv_lift(image_in, image_hidden, EquiConv2dOptions{.kernel_size = 5}, rng);
    PointwiseNonlinearity conv_relu(image_hidden, PointwiseNonlinearity::Function::kReLU);
    EquiConv2d conv(image_hidden, image_hidden, EquiConv2dOptions{.kernel_size = 3}, rng);
    auto conv_net = [&](const std::vector<GeometricTensor>& x) {
      return conv.forward(conv_relu.forward(conv_lift.forward(x[0])));
    };
    EquivarianceCheckOptions quarter;
    for (int g = 0; g < n; ++g) {
      if (group.is_quarter_turn(g)) quarter.elements.push_back(g);
    }
    GeometricTensor image(Tensor::randn({1, 2, 15, 15}, rng), image_in, 1);
    reports.push_back(report(c + "EquiConv2d lift+ReLU+conv, 15x15 noise", "quarter turns",
                             check_equivariance(conv_net, {image}, quarter), kExactBound));
    // The image encoder's trunk (resnet.h): stride-free, pooled over blocks, whole-grid head.
    EquiResNetOptions resnet_options;
    resnet_options.stage_fields = {2, 2};
    resnet_options.blocks_per_stage = 1;
    resnet_options.out_fields = 2;
    const EquiResNet resnet(group, 20, resnet_options, rng);
    GeometricTensor photo(Tensor::randn({1, 3, 20, 20}, rng), resnet.in_type(), 1);
    reports.push_back(report(c + "EquiResNet [2,2], 20x20 noise", "quarter turns",
                             check_equivariance(resnet, photo, quarter), kExactBound));
    if (n == 8) {
      EquivarianceCheckOptions odd;
      odd.elements = {1, 3, 5, 7};
      odd.mask_radius = 13;
      GeometricTensor smooth(smooth_test_images(1, 2, 41, 16, rng), image_in, 1);
      reports.push_back(report(c + "EquiConv2d lift+ReLU+conv, smooth 41x41", "45-degree turns",
                               check_equivariance(conv_net, {smooth}, odd), k45DegreeBound));
    }
  }
  return reports;
}

std::string format_equivariance_reports(const std::vector<EquivarianceReport>& reports) {
  std::string out = "equivariance (max relative error ||f(gx) - g f(x)|| / ||f(x)||, float32)\n";
  char line[256];
  for (const EquivarianceReport& r : reports) {
    std::snprintf(line, sizeof(line), "  %-48s %-16s %9.2e <= %8.1e  %s\n", r.name.c_str(),
                  r.elements.c_str(), r.max_relative_error, r.bound, r.passed ? "PASS" : "FAIL");
    out += line;
  }
  return out;
}

}  // namespace efflow::equi
