// Objective "ddpm": the DDPM baseline of Diffusion Policy / EquiDiff. Epsilon prediction:
//   x_k = sqrt(abar_k) x1 + sqrt(1 - abar_k) eps,  k ~ U{0..K-1},  loss = MSE(eps_theta(x_k, k),
//   eps)
// The field sees the integer step k (time_embedding_scale 1).
#include <cmath>

#include "efflow/policy/flow_path.h"
#include "efflow/policy/noise_schedule.h"
#include "efflow/policy/objective.h"
#include "efflow/registry/plugin_abi.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

class DenoisingDiffusion : public Objective {
 public:
  explicit DenoisingDiffusion(const Params& p) : schedule_(NoiseSchedule::from_params(p, "ddpm")) {}

  LossTerms loss(const VelocityField& field, const Tensor& x1, const Tensor& condition, Rng& rng,
                 const TrainingProgress&) const override {
    const int64_t batch = x1.size(0);
    std::vector<double> k(batch), a(batch), s(batch);
    for (int64_t b = 0; b < batch; ++b) {
      const int64_t step = rng.uniform_int(0, schedule_.steps());
      k[b] = static_cast<double>(step);
      a[b] = std::sqrt(schedule_.alphas_cumprod[step]);
      s[b] = std::sqrt(1.0 - schedule_.alphas_cumprod[step]);
    }
    auto as_tensor = [&](const std::vector<double>& v) {
      return Tensor::from_vector({batch}, std::span<const double>(v)).to(x1.dtype());
    };
    const Tensor noise = Tensor::randn(x1.shape(), rng, x1.dtype());
    const Tensor x_k =
        per_sample(as_tensor(a), x1.dim()) * x1 + per_sample(as_tensor(s), x1.dim()) * noise;
    Tensor total = mse_loss(field.forward(x_k, as_tensor(k), condition), noise);
    return {total, {{"epsilon_mse", total}}};
  }
  std::string default_sampler() const override { return "ddpm"; }
  double time_embedding_scale() const override { return 1.0; }

 private:
  NoiseSchedule schedule_;
};

}  // namespace

}  // namespace efflow

EFFLOW_PLUGIN_LIBRARY("objective_ddpm", "0.1.0",
                      efflow::plugin_entry<efflow::Objective>(
                          "ddpm", "DDPM epsilon prediction (Diffusion Policy baseline)",
                          efflow::noise_schedule_params(), [](const efflow::Params& p) {
                            return new efflow::DenoisingDiffusion(p);
                          }))
