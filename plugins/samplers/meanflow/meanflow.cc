// Sampler "meanflow": MeanFlow's few-step sampler (t = 1 noise -> t = 0 data):
//   z_{t_{i+1}} = z_{t_i} - (t_i - t_{i+1}) u(z_{t_i}, r = t_{i+1}, t = t_i),  t_i = 1 - i/N.
// With nfe = 1 this is x = z - u(z, 0, 1).
#include "efflow/policy/sampler.h"
#include "efflow/registry/plugin_abi.h"
#include "efflow/tensor/ops.h"

namespace efflow {
namespace {

class MeanFlowSampler : public Sampler {
 public:
  explicit MeanFlowSampler(const Params&) {}

  Tensor sample(const VelocityField& field, const Tensor& condition, const Tensor& x0, int nfe,
                Rng& rng, SampleTrace* trace) const override {
    if (nfe < 1) throw UserError("meanflow sampler: nfe must be >= 1, got " + std::to_string(nfe));
    const int64_t batch = x0.size(0);
    Tensor z = x0;
    for (int i = 0; i < nfe; ++i) {
      const double t = 1.0 - static_cast<double>(i) / nfe;
      const double r = 1.0 - static_cast<double>(i + 1) / nfe;
      const Tensor u = field.forward(z, Tensor::full({batch}, t, x0.dtype()), condition,
                                     Tensor::full({batch}, r, x0.dtype()));
      if (trace) {
        trace->times.push_back(1.0 - t);  // path time of SampleTrace: 0 noise, 1 data
        trace->states.push_back(z);
        trace->outputs.push_back(u);
      }
      z = z - u * (t - r);
    }
    if (trace) {
      trace->times.push_back(1.0);  // MeanFlow's t = 0 (data)
      trace->states.push_back(z);
    }
    return z;
  }
};

}  // namespace
}  // namespace efflow

EFFLOW_PLUGIN_LIBRARY("sampler_meanflow", "0.1.0",
                      efflow::plugin_entry<efflow::Sampler>("meanflow",
                                                            "MeanFlow one- or few-step sampler",
                                                            std::vector<efflow::ParamSpec>{},
                                                            [](const efflow::Params& p) {
                                                              return new efflow::MeanFlowSampler(p);
                                                            }))
