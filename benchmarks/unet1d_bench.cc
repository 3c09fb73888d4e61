// unet1d_bench: speed of efflow's ConditionalUnet1D, the network behind every policy.
//   (a) one training step: forward + MSE + backward + AdamW, at --batch
//   (b) one no-grad forward at batch --infer-batch (the 5 candidates of one decision)
// Each is the median over --repeats after --warmup runs. Prints one JSON line with the same keys
// as benchmarks/unet1d_peer_torch.py, so benchmarks/compare_unet1d.py can pair them.
// The flop counts are of the forward pass (multiply-adds x 2 of every conv/linear at the length
// it runs at, see forward_gflop_per_sample); a training step is counted as 3x forward.
#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "bench_timing.h"
#include "efflow/nn/adamw.h"
#include "efflow/nn/conditional_unet1d.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"
#include "efflow/tensor/threads.h"

namespace {

using efflow::bench::median;
using efflow::bench::median_ms;

// Forward FLOPs of the UNet (2 x multiply-adds) at batch 1, from the net's real parameter shapes:
// a linear weight is used once per sample, a conv weight once per position it is applied at.
// That length follows from where the parameter sits in ConditionalUnet1D (horizon T, L levels):
//   down_modules.i.{0,1}   residual blocks at T / 2^i
//   down_modules.i.2       Downsample1d (stride 2): writes T / 2^(i+1)
//   mid_modules            at T / 2^(L-1), the coarsest length
//   up_modules.u.{0,1}     u = 0 is next to mid: at T / 2^(L-1-u)
//   up_modules.u.2         Upsample1d, a ConvTranspose1d: its weight is applied once per *input*
//                          position, T / 2^(L-1-u) (it writes twice that)
//   final_conv             at T
// An unknown conv name throws, so that a change of the network cannot silently miscount.
double forward_gflop_per_sample(const efflow::nn::ConditionalUnet1D& net, int64_t horizon) {
  const int64_t levels = static_cast<int64_t>(net.options().down_dims.size());
  double flop = 0;
  for (const auto& [name, p] : net.named_parameters()) {
    if (p.dim() < 2) continue;  // biases, norms
    int64_t length = 1;         // linear layers
    if (p.dim() == 3) {
      std::vector<std::string> parts;
      std::stringstream stream(name);
      for (std::string part; std::getline(stream, part, '.');) parts.push_back(part);
      int64_t level = -1;
      if (parts[0] == "down_modules")
        level = std::stoll(parts[1]) + (parts[2] == "2" ? 1 : 0);
      else if (parts[0] == "mid_modules")
        level = levels - 1;
      else if (parts[0] == "up_modules")
        level = levels - 1 - std::stoll(parts[1]);
      else if (parts[0] == "final_conv")
        level = 0;
      if (level < 0 || level >= levels)
        throw std::runtime_error("unet1d_bench: no length known for conv weight " + name);
      length = horizon >> level;
    }
    flop += 2.0 * static_cast<double>(p.numel()) * static_cast<double>(length);
  }
  return flop / 1e9;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Speed of efflow's ConditionalUnet1D (training step and batched inference)"};
  std::vector<int64_t> dims = {64, 128, 256};
  int64_t batch = 64, horizon = 16, action_dim = 10, cond_dim = 128, embed_dim = 64;
  int64_t infer_batch = 5;
  int threads = 2, warmup = 3, repeats = 15;
  app.add_option("--dims", dims, "UNet down dims")->delimiter(',');
  app.add_option("--batch", batch, "Training batch size");
  app.add_option("--horizon", horizon, "Prediction horizon Tp");
  app.add_option("--action-dim", action_dim, "Action dimension Da");
  app.add_option("--cond-dim", cond_dim, "Global condition dimension");
  app.add_option("--embed-dim", embed_dim, "Diffusion step embedding dimension d");
  app.add_option("--infer-batch", infer_batch, "Batch of the no-grad forward");
  app.add_option("--threads", threads, "Threads");
  app.add_option("--warmup", warmup, "Untimed runs before measuring");
  app.add_option("--repeats", repeats, "Timed runs (median reported)");
  CLI11_PARSE(app, argc, argv);

  efflow::set_num_threads(threads);
  efflow::Rng rng(0);
  efflow::nn::ConditionalUnet1DOptions options;
  options.input_dim = action_dim;
  options.global_cond_dim = cond_dim;
  options.diffusion_step_embed_dim = embed_dim;
  options.down_dims = dims;
  efflow::nn::ConditionalUnet1D net(options, rng);
  efflow::nn::AdamWOptions adam;
  adam.lr = 1e-4;
  adam.beta1 = 0.95;
  adam.weight_decay = 1e-6;
  efflow::nn::AdamW optimizer(net.named_parameters(), adam);

  using efflow::Tensor;
  const Tensor x = Tensor::randn({batch, horizon, action_dim}, rng);
  const Tensor t = Tensor::rand({batch}, rng);
  const Tensor cond = Tensor::randn({batch, cond_dim}, rng);
  const Tensor target = Tensor::randn({batch, horizon, action_dim}, rng);
  const double train_ms = median_ms(warmup, repeats, [&] {
    optimizer.zero_grad();
    Tensor loss = efflow::mse_loss(net.forward(x, t, cond), target);
    loss.backward();
    optimizer.step();
  });

  net.eval();
  const Tensor xi = Tensor::randn({infer_batch, horizon, action_dim}, rng);
  const Tensor ti = Tensor::rand({infer_batch}, rng);
  const Tensor ci = Tensor::randn({infer_batch, cond_dim}, rng);
  const double infer_ms = median_ms(warmup * 3, repeats * 4, [&] {
    efflow::NoGradGuard no_grad;
    Tensor y = net.forward(xi, ti, ci);
  });

  const double forward_gflop = forward_gflop_per_sample(net, horizon);
  const double train_gflop = 3.0 * forward_gflop * static_cast<double>(batch);
  const double infer_gflop = forward_gflop * static_cast<double>(infer_batch);
  nlohmann::json out = {{"impl", "efflow"},
                        {"params", net.parameter_count()},
                        {"train_step_ms", train_ms},
                        {"infer_ms", infer_ms},
                        {"threads", threads},
                        {"dims", dims},
                        {"batch", batch},
                        {"train_gflops", train_gflop / (train_ms * 1e-3)},
                        {"infer_gflops", infer_gflop / (infer_ms * 1e-3)},
                        {"sgemm_gflops", efflow::bench::sgemm_peak_gflops(threads)}};
  std::cout << out.dump() << std::endl;
  return 0;
}
