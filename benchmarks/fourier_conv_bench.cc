// fourier_conv_bench: would the group-Fourier form of the C8 regular-to-regular convolution be
// faster than efflow's dense form (one conv2d with the expanded filter)?
//
// (a) Structure. The filter between two regular fields is W [8, 8, K, K]; in the real Fourier
//     basis D of the regular representation (frequency-major: 0, 1, 1, 2, 2, 3, 3, 4) it is
//     D W D^T, block-diagonal only for radial filters. The program expands every element of
//     efflow's steerable basis (conv2d.h) for each kernel size, transforms it and prints which
//     (output frequency, input frequency) blocks carry energy, and the real multiplies per pixel
//     and field pair of the block form against the dense form's 64 * K * K.
// (b) Speed. The block form's convolutions at the shapes of image_equi's stages (frequency-
//     major channels, so each output frequency reads one contiguous range of input channels):
//     one conv2d per output frequency over its input range, plus the two channel transforms
//     as 1x1 convolutions, against the dense conv2d; forward + backward (input and weight
//     gradients) at --batch images, medians over --repeats, alternating the two forms.
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <vector>

#include "bench_timing.h"
#include "efflow/equi/conv2d.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"
#include "efflow/tensor/threads.h"

namespace {

using namespace efflow;

constexpr int kN = 8;
// Frequency of each row of the frequency-major real Fourier basis, and the blocks' sizes.
constexpr int kRowFrequency[kN] = {0, 1, 1, 2, 2, 3, 3, 4};
constexpr int kBlockSize[5] = {1, 2, 2, 2, 1};
constexpr int kBlockStart[5] = {0, 1, 3, 5, 7};

// D [8, 8]: rows the real Fourier basis of the regular representation (orthonormal).
Eigen::MatrixXd fourier_basis() {
  Eigen::MatrixXd d(kN, kN);
  for (int a = 0; a < kN; ++a) {
    d(0, a) = 1 / std::sqrt(double(kN));
    for (int k = 1; k < kN / 2; ++k) {
      d(2 * k - 1, a) = std::sqrt(2.0 / kN) * std::cos(2 * M_PI * k * a / kN);
      d(2 * k, a) = std::sqrt(2.0 / kN) * std::sin(2 * M_PI * k * a / kN);
    }
    d(kN - 1, a) = (a % 2 ? -1 : 1) / std::sqrt(double(kN));
  }
  return d;
}

// Energy of each frequency block of the basis' filters in the Fourier basis: [5][5].
std::vector<std::vector<double>> block_energy(int64_t kernel) {
  const equi::CyclicGroup group(kN);
  const equi::Representation regular = equi::Representation::regular(group);
  const Eigen::MatrixXd& basis = equi::steerable_filter_basis(regular, regular, kernel, 0.6);
  const Eigen::MatrixXd d = fourier_basis();
  std::vector<std::vector<double>> energy(5, std::vector<double>(5, 0.0));
  const int64_t taps = kernel * kernel;
  for (int64_t e = 0; e < basis.rows(); ++e) {
    for (int64_t t = 0; t < taps; ++t) {
      Eigen::MatrixXd w(kN, kN);
      for (int o = 0; o < kN; ++o)
        for (int i = 0; i < kN; ++i) w(o, i) = basis(e, (o * kN + i) * taps + t);
      const Eigen::MatrixXd f = d * w * d.transpose();
      for (int o = 0; o < kN; ++o)
        for (int i = 0; i < kN; ++i)
          energy[kRowFrequency[o]][kRowFrequency[i]] += f(o, i) * f(o, i);
    }
  }
  return energy;
}

// The input channel range (in blocks of `fields` channels per Fourier row) that output
// frequency n reads: the rows of the frequencies whose block with n carries energy.
struct Range {
  int begin = kN, end = 0;  // Fourier rows
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Dense against group-Fourier form of the C8 regular-to-regular convolution"};
  int64_t batch = 128;
  std::vector<int64_t> fields = {2, 4, 8, 16}, sizes = {76, 38, 19, 10};
  std::vector<int64_t> kernels = {3, 5};
  int threads = 1, warmup = 1, repeats = 5;
  app.add_option("--batch", batch, "images (64 windows x 2 steps)")->check(CLI::Range(1, 4096));
  app.add_option("--fields", fields, "regular fields in and out, one per stage");
  app.add_option("--sizes", sizes, "image side of each stage");
  app.add_option("--kernels", kernels, "kernel sizes for the structure table");
  app.add_option("--threads", threads)->check(CLI::Range(1, 1024));
  app.add_option("--warmup", warmup)->check(CLI::Range(0, 100));
  app.add_option("--repeats", repeats)->check(CLI::Range(1, 1000));
  CLI11_PARSE(app, argc, argv);
  if (fields.size() != sizes.size()) {
    std::fprintf(stderr, "--fields and --sizes: expected one size per stage\n");
    return 2;
  }
  set_num_threads(threads);

  // (a) Structure.
  std::vector<Range> reads(5);
  for (int64_t k : kernels) {
    const auto energy = block_energy(k);
    double total = 0;
    for (const auto& row : energy)
      for (double v : row) total += v;
    std::printf("kernel %lldx%lld: energy of the (output, input) frequency blocks / total\n",
                static_cast<long long>(k), static_cast<long long>(k));
    std::printf("| out \\ in | 0 | 1 | 2 | 3 | 4 |\n|---|---|---|---|---|---|\n");
    int multiplies = 0;
    for (int n = 0; n < 5; ++n) {
      std::printf("| %d |", n);
      Range r;
      for (int m = 0; m < 5; ++m) {
        const double share = energy[n][m] / total;
        std::printf(" %.2g |", share);
        if (share > 1e-12) {
          r.begin = std::min(r.begin, kBlockStart[m]);
          r.end = std::max(r.end, kBlockStart[m] + kBlockSize[m]);
          multiplies += kBlockSize[n] * kBlockSize[m];
        }
      }
      std::printf("\n");
      if (k == 3) reads[n] = r;
    }
    std::printf("real multiplies per pixel and field pair per tap: block form %d, dense %d\n\n",
                multiplies, kN * kN);
  }
  for (const Range& r : reads) {
    if (r.begin >= r.end) {
      std::fprintf(stderr, "the 3x3 structure table is needed (--kernels 3)\n");
      return 2;
    }
  }

  // (b) Speed at the stages' shapes.
  std::printf("| fields | size | dense ms | block convs ms | + transforms ms | ratio |\n");
  std::printf("|---|---|---|---|---|---|\n");
  Rng rng(0);
  for (size_t s = 0; s < fields.size(); ++s) {
    const int64_t f = fields[s], c = kN * f, size = sizes[s];
    const Tensor x = Tensor::randn({batch, c, size, size}, rng).set_requires_grad(true);
    const Tensor probe = Tensor::randn({batch, c, size, size}, rng);
    const Tensor dense_w = Tensor::randn({c, c, 3, 3}, rng).set_requires_grad(true);
    const Tensor to_fourier = Tensor::randn({c, c, 1, 1}, rng).set_requires_grad(true);
    const Tensor from_fourier = Tensor::randn({c, c, 1, 1}, rng).set_requires_grad(true);
    std::vector<Tensor> block_w;
    for (int n = 0; n < 5; ++n) {
      block_w.push_back(
          Tensor::randn({kBlockSize[n] * f, (reads[n].end - reads[n].begin) * f, 3, 3}, rng)
              .set_requires_grad(true));
    }
    Conv2dOptions same;
    same.padding = {1, 1};
    auto dense = [&] { sum(conv2d(x, dense_w, {}, same) * probe).backward(); };
    auto blocks = [&](bool transforms) {
      const Tensor xf = transforms ? conv2d(x, to_fourier, {}) : x;
      std::vector<Tensor> parts;
      for (int n = 0; n < 5; ++n) {
        parts.push_back(
            conv2d(slice(xf, 1, reads[n].begin * f, reads[n].end * f), block_w[n], {}, same));
      }
      Tensor y = concat(parts, 1);
      if (transforms) y = conv2d(y, from_fourier, {});
      sum(y * probe).backward();
    };
    std::vector<double> dense_ms, block_ms, full_ms;
    for (int round = 0; round < repeats; ++round) {
      dense_ms.push_back(bench::median_ms(round == 0 ? warmup : 0, 1, dense));
      block_ms.push_back(bench::median_ms(round == 0 ? warmup : 0, 1, [&] { blocks(false); }));
      full_ms.push_back(bench::median_ms(round == 0 ? warmup : 0, 1, [&] { blocks(true); }));
    }
    const double d = bench::median(dense_ms), b = bench::median(block_ms),
                 t = bench::median(full_ms);
    std::printf("| %lld | %lld | %.1f | %.1f | %.1f | %.2f |\n", static_cast<long long>(f),
                static_cast<long long>(size), d, b, t, t / d);
    const nlohmann::json j = {{"fields", f},
                              {"size", size},
                              {"batch", batch},
                              {"threads", threads},
                              {"dense_ms", d},
                              {"block_ms", b},
                              {"block_with_transforms_ms", t}};
    std::fprintf(stderr, "%s\n", j.dump().c_str());
  }
  return 0;
}
