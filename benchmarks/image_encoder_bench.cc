// image_encoder_bench: speed of the image encoders of the visuomotor policies.
//   (a) one training step of the encoder: forward of every camera's images at --batch windows x
//       --steps history steps, a scalar loss (the features against fixed random weights),
//       backward; the optimiser is left out (it is the same for any encoder of this size)
//   (b) one no-grad forward of a single observation (1 window), what a policy decision costs
// --encoder cnn: Diffusion Policy's (one ResNet-18 with GroupNorm and spatial softmax per
// camera, nn/resnet_encoder.h); --encoder equi: the paper's (an EquiResNet on the first camera,
// a ResNet-18 on the others). Medians over --repeats after --warmup runs; one JSON line with the
// keys of benchmarks/image_encoder_peer_torch.py, the PyTorch peer of --encoder cnn.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <iostream>
#include <nlohmann/json.hpp>
#include <vector>

#include "bench_timing.h"
#include "efflow/equi/resnet.h"
#include "efflow/nn/resnet_encoder.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"
#include "efflow/tensor/threads.h"

namespace {

using namespace efflow;

using efflow::bench::median_ms;

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Image encoder speed: training step and one decision's forward"};
  std::string encoder = "cnn";
  int64_t batch = 64, steps = 2, cameras = 2, size = 76, base_width = 64, channels_per_group = 16;
  std::vector<int64_t> stage_fields = {4, 8, 16, 32};
  int64_t trunk_out_fields = 32, feature_dim = 64;
  int threads = 2, warmup = 2, repeats = 7;
  app.add_option("--encoder", encoder, "cnn or equi")->check(CLI::IsMember({"cnn", "equi"}));
  app.add_option("--batch", batch, "windows per training step")->check(CLI::Range(1, 4096));
  app.add_option("--steps", steps, "observation history To")->check(CLI::Range(1, 16));
  app.add_option("--cameras", cameras, "cameras per step")->check(CLI::Range(1, 8));
  app.add_option("--size", size, "image side (the crop)")->check(CLI::Range(32, 512));
  app.add_option("--base-width", base_width, "ResNet-18 stem width")->check(CLI::Range(1, 1024));
  app.add_option("--channels-per-group", channels_per_group, "GroupNorm")
      ->check(CLI::Range(1, 1024));
  app.add_option("--stage-fields", stage_fields, "EquiResNet regular fields per stage");
  app.add_option("--trunk-out-fields", trunk_out_fields, "EquiResNet output fields")
      ->check(CLI::Range(1, 65536));
  app.add_option("--feature-dim", feature_dim, "ResNet-18 features")->check(CLI::Range(1, 65536));
  app.add_option("--threads", threads, "GEMM threads")->check(CLI::Range(1, 1024));
  app.add_option("--warmup", warmup)->check(CLI::Range(0, 1000));
  app.add_option("--repeats", repeats)->check(CLI::Range(1, 1000));
  CLI11_PARSE(app, argc, argv);
  set_num_threads(threads);

  Rng rng(0);
  nn::ResNet18EncoderOptions plain;
  plain.base_width = base_width;
  plain.channels_per_group = channels_per_group;
  plain.feature_dim = feature_dim;
  std::vector<std::shared_ptr<nn::ResNet18Encoder>> plain_nets;
  std::shared_ptr<equi::EquiResNet> equi_net;
  const equi::CyclicGroup group(8);
  int64_t parameters = 0;
  for (int64_t c = 0; c < cameras; ++c) {
    if (encoder == "equi" && c == 0) {
      equi::EquiResNetOptions o;
      o.stage_fields = stage_fields;
      o.out_fields = trunk_out_fields;
      equi_net = std::make_shared<equi::EquiResNet>(group, size, o, rng);
      parameters += equi_net->parameter_count();
    } else {
      plain_nets.push_back(std::make_shared<nn::ResNet18Encoder>(plain, rng));
      parameters += plain_nets.back()->parameter_count();
    }
  }
  auto images = [&](int64_t n) {
    std::vector<Tensor> per_camera;
    for (int64_t c = 0; c < cameras; ++c)
      per_camera.push_back(Tensor::rand({n, 3, size, size}, rng));
    return per_camera;
  };
  auto encode = [&](const std::vector<Tensor>& x) {
    std::vector<Tensor> features;
    size_t next = 0;
    if (equi_net) {
      features.push_back(
          equi_net->forward(equi::GeometricTensor(x[next++], equi_net->in_type(), 1)).tensor());
    }
    for (const auto& net : plain_nets) features.push_back(net->forward(x[next++]));
    return concat(features, 1);
  };
  const std::vector<Tensor> train_images = images(batch * steps);
  Tensor weights;
  const double train_ms = median_ms(warmup, repeats, [&] {
    const Tensor features = encode(train_images);
    if (!weights.defined()) weights = Tensor::randn(features.shape(), rng);
    sum(features * weights).backward();
  });
  const std::vector<Tensor> one = images(steps);
  const double infer_ms = median_ms(warmup, repeats, [&] {
    NoGradGuard no_grad;
    encode(one);
  });
  nlohmann::json j = {
      {"impl", "efflow"},    {"encoder", encoder},       {"batch", batch},
      {"steps", steps},      {"cameras", cameras},       {"size", size},
      {"threads", threads},  {"parameters", parameters}, {"train_step_ms", train_ms},
      {"infer_ms", infer_ms}};
  std::cout << j.dump() << "\n";
  return 0;
}
