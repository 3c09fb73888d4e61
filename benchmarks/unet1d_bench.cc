// unet1d_bench: speed of efflow's ConditionalUnet1D, the network behind every policy.
//   (a) one training step: forward + MSE + backward + AdamW, at --batch
//   (b) one no-grad forward at batch --infer-batch (the 5 candidates of one decision)
// Each is the median over --repeats after --warmup runs. Prints one JSON line with the same keys
// as benchmarks/unet1d_peer_torch.py, so benchmarks/compare_unet1d.py can pair them.
// The flop counts are of the forward pass (multiply-adds x 2 of every conv/linear); a
// training step is counted as 3x forward.
#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <iostream>
#include <nlohmann/json.hpp>

#include "efflow/nn/adamw.h"
#include "efflow/nn/conditional_unet1d.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"
#include "efflow/tensor/threads.h"

namespace {

using Clock = std::chrono::steady_clock;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

template <class F>
double median_ms(int warmup, int repeats, F&& f) {
  for (int i = 0; i < warmup; ++i) f();
  std::vector<double> times;
  for (int i = 0; i < repeats; ++i) {
    const auto start = Clock::now();
    f();
    times.push_back(std::chrono::duration<double, std::milli>(Clock::now() - start).count());
  }
  return median(times);
}

// GFLOP/s of a large float32 GEMM on the same threads: the machine's practical ceiling.
double sgemm_gflops(int threads) {
  const int n = 1024;
  Eigen::MatrixXf a = Eigen::MatrixXf::Random(n, n), b = Eigen::MatrixXf::Random(n, n), c(n, n);
  const double ms = median_ms(2, 7, [&] { c.noalias() = a * b; });
  return 2.0 * n * n * n / (ms * 1e6);
}

// Forward multiply-adds of the UNet, counted layer by layer from its parameters: every
// weight of a conv/linear is used once per output position.
double forward_gflop(const efflow::nn::ConditionalUnet1D& net, int64_t batch, int64_t horizon) {
  double flop = 0;
  // Convolution weights [Cout, Cin, K] run at the length of their level; linear weights once.
  // The level lengths are horizon / 2^level; we approximate each conv at the length of the level
  // it belongs to by name: down_modules.L / up_modules.L / mid_modules / final_conv.
  const int64_t levels = static_cast<int64_t>(net.options().down_dims.size());
  for (const auto& [name, p] : net.named_parameters()) {
    if (p.dim() < 2) continue;
    int64_t length = 1;
    if (p.dim() == 3) {
      int64_t level = 0;
      if (name.rfind("down_modules.", 0) == 0) level = std::stoll(name.substr(13, 1));
      if (name.rfind("mid_modules.", 0) == 0) level = levels - 1;
      if (name.rfind("up_modules.", 0) == 0) level = levels - 2 - std::stoll(name.substr(11, 1));
      length = horizon >> std::max<int64_t>(level, 0);
      // The downsample conv of a level writes at the next level's length; the upsample at
      // twice its input length. These corrections are small; ignore them.
    }
    flop += 2.0 * static_cast<double>(p.numel()) * static_cast<double>(length);
  }
  return flop * static_cast<double>(batch) / 1e9;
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

  const double train_gflop = 3.0 * forward_gflop(net, batch, horizon);
  const double infer_gflop = forward_gflop(net, infer_batch, horizon);
  nlohmann::json out = {{"impl", "efflow"},
                        {"params", net.parameter_count()},
                        {"train_step_ms", train_ms},
                        {"infer_ms", infer_ms},
                        {"threads", threads},
                        {"dims", dims},
                        {"batch", batch},
                        {"train_gflops", train_gflop / (train_ms * 1e-3)},
                        {"infer_gflops", infer_gflop / (infer_ms * 1e-3)},
                        {"sgemm_gflops", sgemm_gflops(threads)}};
  std::cout << out.dump() << std::endl;
  return 0;
}
