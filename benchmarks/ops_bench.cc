// Micro-benchmarks of the tensor kernels that dominate the ConditionalUnet1D training step
// (conv1d k=5 and k=3 stride 2, conv_transpose1d k=4 stride 2, group_norm) at the UNet's shapes
// (batch 64, down_dims 64,128,256, horizon 16, and the main job's per-slice widths 16, 32, 64).
// Threads: EFFLOW_NUM_THREADS (default 2 here, the setting the UNet benchmark compares at).
//   ./ops_bench --benchmark_filter=Conv1d
#include <benchmark/benchmark.h>

#include <cstdlib>

#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"
#include "efflow/tensor/threads.h"

namespace efflow {
namespace {

void use_threads() {
  static const bool once = [] {
    if (!std::getenv("EFFLOW_NUM_THREADS")) set_num_threads(2);
    return true;
  }();
  (void)once;
}

// Square SGEMM, the roofline the convolutions are measured against. Arg: n.
void Matmul(benchmark::State& state) {
  use_threads();
  Rng rng(1);
  const int64_t n = state.range(0);
  const Tensor a = Tensor::randn({n, n}, rng), b = Tensor::randn({n, n}, rng);
  NoGradGuard no_grad;
  for (auto _ : state) benchmark::DoNotOptimize(matmul(a, b).data<float>());
  state.counters["GFLOP/s"] = benchmark::Counter(
      2.0 * n * n * n, benchmark::Counter::kIsIterationInvariantRate, benchmark::Counter::kIs1000);
}

// Args: batch, in channels, out channels, length, kernel, stride.
void Conv1dForward(benchmark::State& state) {
  use_threads();
  Rng rng(1);
  const int64_t b = state.range(0), cin = state.range(1), cout = state.range(2);
  const int64_t t = state.range(3), k = state.range(4), s = state.range(5);
  const Tensor x = Tensor::randn({b, cin, t}, rng), w = Tensor::randn({cout, cin, k}, rng);
  const Tensor bias = Tensor::randn({cout}, rng);
  const Conv1dOptions o{.stride = s, .padding = k / 2};
  NoGradGuard no_grad;
  for (auto _ : state) benchmark::DoNotOptimize(conv1d(x, w, bias, o).data<float>());
  const double flops = 2.0 * b * cout * cin * k * ((t + 2 * (k / 2) - k) / s + 1);
  state.counters["GFLOP/s"] = benchmark::Counter(
      flops, benchmark::Counter::kIsIterationInvariantRate, benchmark::Counter::kIs1000);
}

void Conv1dForwardBackward(benchmark::State& state) {
  use_threads();
  Rng rng(1);
  const int64_t b = state.range(0), cin = state.range(1), cout = state.range(2);
  const int64_t t = state.range(3), k = state.range(4), s = state.range(5);
  Tensor x = Tensor::randn({b, cin, t}, rng).set_requires_grad();
  Tensor w = Tensor::randn({cout, cin, k}, rng).set_requires_grad();
  Tensor bias = Tensor::randn({cout}, rng).set_requires_grad();
  const Conv1dOptions o{.stride = s, .padding = k / 2};
  const Tensor seed = Tensor::randn(conv1d(x.detach(), w.detach(), bias.detach(), o).shape(), rng);
  for (auto _ : state) {
    conv1d(x, w, bias, o).backward(seed);
    benchmark::DoNotOptimize(w.grad().data<float>());
    x.zero_grad();
    w.zero_grad();
    bias.zero_grad();
  }
  const double flops = 3 * 2.0 * b * cout * cin * k * ((t + 2 * (k / 2) - k) / s + 1);
  state.counters["GFLOP/s"] = benchmark::Counter(
      flops, benchmark::Counter::kIsIterationInvariantRate, benchmark::Counter::kIs1000);
}

// Args: batch, channels, length (kernel 4, stride 2, padding 1: length doubles).
void ConvTranspose1dForwardBackward(benchmark::State& state) {
  use_threads();
  Rng rng(1);
  const int64_t b = state.range(0), c = state.range(1), t = state.range(2);
  Tensor x = Tensor::randn({b, c, t}, rng).set_requires_grad();
  Tensor w = Tensor::randn({c, c, 4}, rng).set_requires_grad();
  Tensor bias = Tensor::randn({c}, rng).set_requires_grad();
  const ConvTranspose1dOptions o{.stride = 2, .padding = 1};
  const Tensor seed = Tensor::randn({b, c, 2 * t}, rng);
  for (auto _ : state) {
    conv_transpose1d(x, w, bias, o).backward(seed);
    benchmark::DoNotOptimize(w.grad().data<float>());
    x.zero_grad();
    w.zero_grad();
    bias.zero_grad();
  }
}

// Args: batch, channels, length (8 groups).
void GroupNormForward(benchmark::State& state) {
  use_threads();
  Rng rng(1);
  const Tensor x = Tensor::randn({state.range(0), state.range(1), state.range(2)}, rng);
  const Tensor w = Tensor::randn({state.range(1)}, rng), b = Tensor::randn({state.range(1)}, rng);
  NoGradGuard no_grad;
  for (auto _ : state) benchmark::DoNotOptimize(group_norm(x, 8, w, b).data<float>());
}

void GroupNormForwardBackward(benchmark::State& state) {
  use_threads();
  Rng rng(1);
  Tensor x = Tensor::randn({state.range(0), state.range(1), state.range(2)}, rng);
  Tensor w = Tensor::randn({state.range(1)}, rng), b = Tensor::randn({state.range(1)}, rng);
  x.set_requires_grad();
  w.set_requires_grad();
  b.set_requires_grad();
  const Tensor seed = Tensor::randn(x.shape(), rng);
  for (auto _ : state) {
    group_norm(x, 8, w, b).backward(seed);
    benchmark::DoNotOptimize(x.grad().data<float>());
    x.zero_grad();
    w.zero_grad();
    b.zero_grad();
  }
}

void unet_conv_shapes(benchmark::internal::Benchmark* bench) {
  // The main job's C8 UNet (per-slice widths 16, 32, 64): a train step's forward is 512 windows
  // (64 samples x 8 group slices), a decision's 40 (5 candidates x 8).
  for (auto [b, cin, cout, t] : std::initializer_list<std::array<int64_t, 4>>{{512, 16, 16, 16},
                                                                              {512, 32, 32, 8},
                                                                              {512, 64, 64, 4},
                                                                              {40, 16, 16, 16},
                                                                              {40, 64, 64, 4}}) {
    bench->Args({b, cin, cout, t, 5, 1});
  }
  // Its down-sampling convolutions.
  bench->Args({512, 16, 16, 16, 3, 2});
  bench->Args({512, 32, 32, 8, 3, 2});
  for (auto [cin, cout, t, k, s] :
       std::initializer_list<std::array<int64_t, 5>>{{64, 64, 16, 5, 1},
                                                     {128, 128, 8, 5, 1},
                                                     {256, 256, 4, 5, 1},
                                                     {512, 128, 4, 5, 1},
                                                     {256, 64, 8, 5, 1},
                                                     {64, 64, 16, 3, 2},
                                                     {128, 128, 8, 3, 2}}) {
    bench->Args({64, cin, cout, t, k, s});
  }
  bench->Unit(benchmark::kMicrosecond);
}

BENCHMARK(Matmul)->Arg(256)->Arg(1024)->Unit(benchmark::kMicrosecond);
BENCHMARK(Conv1dForward)->Apply(unet_conv_shapes);
BENCHMARK(Conv1dForwardBackward)->Apply(unet_conv_shapes);
BENCHMARK(ConvTranspose1dForwardBackward)
    ->Args({64, 128, 4})
    ->Args({64, 64, 8})
    ->Args({512, 32, 4})  // the main job's up-sampling
    ->Args({512, 16, 8})
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(GroupNormForward)
    ->Args({64, 64, 16})
    ->Args({64, 128, 8})
    ->Args({64, 256, 4})
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(GroupNormForwardBackward)
    ->Args({64, 64, 16})
    ->Args({64, 128, 8})
    ->Args({64, 256, 4})
    ->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace efflow

BENCHMARK_MAIN();
