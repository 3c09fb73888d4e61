// Objective: (field, clean actions x1, condition, rng) -> named loss terms. The trainer
// differentiates `total`; the other terms are logged. Plugins of kind "objective".
//
// Time convention of the flow objectives (reference code): t = 0 is noise, t = 1 is data,
// x_t = t x1 + (1 - t) x0. MeanFlow uses its own convention internally and says so.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "efflow/policy/velocity_field.h"

namespace efflow {

struct LossTerms {
  Tensor total;                                       // scalar
  std::vector<std::pair<std::string, Tensor>> terms;  // scalars, for logging
};

class EFFLOW_EXPORT Objective {
 public:
  static constexpr const char* kKind = "objective";
  virtual ~Objective() = default;
  virtual LossTerms loss(const VelocityField& field, const Tensor& x1, const Tensor& condition,
                         Rng& rng) const = 0;
  // The sampler used when the config names none (e.g. "euler" for cfm and fabo).
  virtual std::string default_sampler() const = 0;
  virtual double time_embedding_scale() const { return 99.0; }
  virtual bool uses_second_time() const { return false; }
};

}  // namespace efflow
