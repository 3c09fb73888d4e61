// Sampler "euler": forward Euler on the flow ODE from noise (t = eps) to data (t = 1), as the
// reference: step i at t_i = i/N (1 - eps) + eps with dt = 1/N, N = nfe.
#include "efflow/policy/sampler.h"
#include "efflow/registry/plugin_abi.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

class EulerSampler : public Sampler {
 public:
  explicit EulerSampler(const Params& p) : eps_(p.get_double("eps")) {}

  Tensor sample(const VelocityField& field, const Tensor& condition, const Tensor& x0, int nfe,
                Rng& rng, SampleTrace* trace) const override {
    if (nfe < 1) throw UserError("euler: nfe must be >= 1, got " + std::to_string(nfe));
    const int64_t batch = x0.size(0);
    const double dt = 1.0 / nfe;
    Tensor x = x0;
    for (int i = 0; i < nfe; ++i) {
      const double t = static_cast<double>(i) / nfe * (1.0 - eps_) + eps_;
      const Tensor u = field.forward(x, Tensor::full({batch}, t, x0.dtype()), condition);
      if (trace) {
        trace->times.push_back(t);
        trace->states.push_back(x);
        trace->outputs.push_back(u);
      }
      x = x + u * dt;
    }
    if (trace) {
      // As the reference, the steps use dt = 1/N while the grid advances by (1 - eps)/N, so the
      // last step formally ends at 1 + eps/N; the trace records the data end, 1, which keeps
      // the recorded times evenly spaced by (1 - eps)/N (SampleTrace).
      trace->times.push_back(1.0);
      trace->states.push_back(x);
    }
    return x;
  }

 private:
  double eps_;
};

}  // namespace
}  // namespace efflow

EFFLOW_PLUGIN_LIBRARY("sampler_euler", "0.1.0",
                      efflow::plugin_entry<efflow::Sampler>(
                          "euler", "Euler integration of the flow ODE (nfe steps)",
                          std::vector<efflow::ParamSpec>{{"eps", efflow::ParamType::kDouble, 0.01,
                                                          "first time: t_i = i/N (1 - eps) + eps"}},
                          [](const efflow::Params& p) { return new efflow::EulerSampler(p); }))
