// Timing helpers shared by the benchmark programs: the median of a sample, the median
// milliseconds of a function over repeated runs after warm-up, and the SGEMM peak.
#pragma once

#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

#include "efflow/tensor/ops.h"
#include "efflow/tensor/tensor.h"
#include "efflow/tensor/threads.h"

namespace efflow::bench {

// The median of `v` (the mean of the middle two for an even count); NaN when `v` is empty.
inline double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

template <class F>
double median_ms(int warmup, int repeats, F&& f) {
  for (int i = 0; i < warmup; ++i) f();
  std::vector<double> times;
  for (int i = 0; i < repeats; ++i) {
    const auto start = std::chrono::steady_clock::now();
    f();
    times.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
            .count());
  }
  return median(times);
}

// GFLOP/s of a large float32 product through the engine's matmul on `threads` threads (left
// set): the machine's practical ceiling for the products of a network, a roofline's peak.
inline double sgemm_peak_gflops(int threads, int64_t n = 1536) {
  set_num_threads(threads);
  Rng rng(7);
  const Tensor a = Tensor::randn({n, n}, rng), b = Tensor::randn({n, n}, rng);
  const double ms = median_ms(2, 7, [&] { matmul(a, b); });
  return 2.0 * static_cast<double>(n) * n * n / (ms * 1e6);
}

}  // namespace efflow::bench
