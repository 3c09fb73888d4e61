// `efflow selfcheck`: a one-screen summary that the engine's numbers are right on this build:
// gradient checks (float64, 4-point stencil) of every layer kind and of a small
// ConditionalUnet1D, and the equivariance errors of the equivariant modules. Exit code 1 if
// any check fails. The full per-op checks are the test suite (tests/tensor, tests/equi).
#include "efflow/equi/selfcheck.h"

#include <chrono>
#include <cstdio>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "command.h"
#include "efflow/nn/conditional_unet1d.h"
#include "efflow/nn/conv.h"
#include "efflow/nn/linear.h"
#include "efflow/nn/normalization.h"
#include "efflow/tensor/gradcheck.h"
#include "efflow/tensor/ops.h"

namespace efflow::app {
namespace {

struct GradCase {
  std::string name;
  std::shared_ptr<nn::Module> module;  // converted to float64
  std::vector<Tensor> inputs;          // float64, requires grad
  std::function<Tensor(const std::vector<Tensor>&)> f;
};

Tensor input64(const Shape& shape, Rng& rng) {
  Tensor t = Tensor::randn(shape, rng, DType::kFloat64);
  t.set_requires_grad();
  return t;
}

std::vector<GradCase> gradient_cases() {
  Rng rng(7);
  std::vector<GradCase> cases;
  auto unary = [&](std::string name, std::shared_ptr<nn::UnaryModule> m, const Shape& shape) {
    m->to(DType::kFloat64);
    cases.push_back({std::move(name), m, {input64(shape, rng)}, [m](const std::vector<Tensor>& in) {
                       return m->forward(in[0]);
                     }});
  };
  unary("Linear(6, 5)", std::make_shared<nn::Linear>(6, 5, rng), {3, 6});
  unary("Conv1d(4, 6, k=5, pad 2)",
        std::make_shared<nn::Conv1d>(4, 6, 5, rng, Conv1dOptions{.padding = 2}), {2, 4, 8});
  unary("Conv1d(4, 4, k=3, stride 2)",
        std::make_shared<nn::Conv1d>(4, 4, 3, rng, Conv1dOptions{.stride = 2, .padding = 1}),
        {2, 4, 8});
  unary("ConvTranspose1d(4, 4, k=4, stride 2)",
        std::make_shared<nn::ConvTranspose1d>(4, 4, 4, rng,
                                              ConvTranspose1dOptions{.stride = 2, .padding = 1}),
        {2, 4, 4});
  unary("Conv2d(3, 4, 3x3, stride 2, pad 1)",
        std::make_shared<nn::Conv2d>(3, 4, std::array<int64_t, 2>{3, 3}, rng,
                                     Conv2dOptions{.stride = {2, 2}, .padding = {1, 1}}),
        {2, 3, 6, 6});
  unary("GroupNorm(2 groups, 6 channels)", std::make_shared<nn::GroupNorm>(2, 6), {2, 6, 5});

  nn::ConditionalUnet1DOptions options;
  options.input_dim = 2;
  options.global_cond_dim = 3;
  options.diffusion_step_embed_dim = 8;
  options.down_dims = {8, 16};
  options.kernel_size = 3;
  options.n_groups = 2;
  auto unet = std::make_shared<nn::ConditionalUnet1D>(options, rng);
  unet->to(DType::kFloat64);
  cases.push_back({"ConditionalUnet1D([8, 16]) input and condition",
                   unet,
                   {input64({2, 4, 2}, rng), input64({2, 3}, rng)},
                   [unet](const std::vector<Tensor>& in) {
                     Tensor t = Tensor::from_vector({2}, {0.3, 0.7}, DType::kFloat64);
                     return unet->forward(in[0], t, in[1]);
                   }});
  return cases;
}

void run_selfcheck() {
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  bool all_ok = true;
  std::printf("efflow selfcheck\n\nGradient checks (float64, 4-point stencil, tolerance 1e-6)\n");
  std::printf("  %-48s %8s %8s %12s  %s\n", "module", "entries", "kinks", "max rel err", "");
  for (GradCase& c : gradient_cases()) {
    std::vector<Tensor> checked = c.inputs;
    for (const Tensor& p : c.module->parameters()) checked.push_back(p);
    GradCheckResult r = gradcheck(c.f, checked);
    all_ok = all_ok && r.ok;
    std::printf("  %-48s %8lld %8lld %12.3e  %s\n", c.name.c_str(),
                static_cast<long long>(r.checked), static_cast<long long>(r.skipped_kinks),
                r.max_relative_error, r.ok ? "ok" : "FAIL");
  }
  std::printf("\n");
  const std::vector<equi::EquivarianceReport> reports = equi::equivariance_selfcheck();
  for (const equi::EquivarianceReport& r : reports) all_ok = all_ok && r.passed;
  std::printf("%s", equi::format_equivariance_reports(reports).c_str());
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  std::printf("\n%s (%.1f s)\n", all_ok ? "all checks passed" : "SOME CHECKS FAILED", seconds);
  if (!all_ok) set_exit_code(1);
}

void setup_selfcheck(CLI::App& parent) {
  CLI::App* cmd = parent.add_subcommand(
      "selfcheck", "Gradient checks and equivariance errors of this build, on one screen");
  cmd->callback(run_selfcheck);
}

}  // namespace
EFFLOW_COMMAND(setup_selfcheck);
}  // namespace efflow::app
