#include "efflow/nn/adamw.h"

#include <Eigen/Core>
#include <cmath>

#include "efflow/tensor/autograd.h"
#include "efflow/tensor/tensor_impl.h"
#include "efflow/tensor/threads.h"

namespace efflow::nn {
namespace {
NamedTensors number_parameters(const std::vector<Tensor>& parameters) {
  NamedTensors named;
  for (size_t i = 0; i < parameters.size(); ++i)
    named.emplace_back(std::to_string(i), parameters[i]);
  return named;
}

template <class T>
void adamw_update(T* p, const T* g, T* m, T* v, int64_t n, double lr, double beta1, double beta2,
                  double eps, double weight_decay, int64_t step) {
  const T decay = static_cast<T>(1.0 - lr * weight_decay);
  const T b1 = static_cast<T>(beta1), b2 = static_cast<T>(beta2);
  const T one_minus_b1 = static_cast<T>(1.0 - beta1), one_minus_b2 = static_cast<T>(1.0 - beta2);
  const double bias_correction1 = 1.0 - std::pow(beta1, static_cast<double>(step));
  const double bias_correction2 = 1.0 - std::pow(beta2, static_cast<double>(step));
  const T step_size = static_cast<T>(lr / bias_correction1);
  const T inv_sqrt_bc2 = static_cast<T>(1.0 / std::sqrt(bias_correction2));
  const T eps_t = static_cast<T>(eps);
  using Array = Eigen::Array<T, Eigen::Dynamic, 1>;
  // Memory bound: one fused pass per chunk, chunks spread over the threads.
  parallel_for(n, 1 << 15, [&](int64_t begin, int64_t end) {
    const int64_t len = end - begin;
    Eigen::Map<Array> P(p + begin, len), M(m + begin, len), V(v + begin, len);
    Eigen::Map<const Array> G(g + begin, len);
    P *= decay;
    M = b1 * M + one_minus_b1 * G;
    V = b2 * V + one_minus_b2 * G * G;
    P -= step_size * M / (V.sqrt() * inv_sqrt_bc2 + eps_t);
  });
}
}  // namespace

AdamW::AdamW(NamedTensors parameters, const AdamWOptions& options) : options_(options) {
  if (!(options.lr >= 0) || !(options.eps >= 0) || !(options.weight_decay >= 0) ||
      !(options.beta1 >= 0 && options.beta1 < 1) || !(options.beta2 >= 0 && options.beta2 < 1))
    throw UserError("AdamW: need lr, eps, weight_decay >= 0 and betas in [0, 1), got lr " +
                    std::to_string(options.lr) + ", betas (" + std::to_string(options.beta1) +
                    ", " + std::to_string(options.beta2) + "), eps " + std::to_string(options.eps) +
                    ", weight_decay " + std::to_string(options.weight_decay));
  for (auto& [name, param] : parameters) {
    EFFLOW_CHECK(param.defined() && param.is_leaf()) << "AdamW: parameter " << name;
    state_.push_back({name, param, Tensor::zeros(param.shape(), param.dtype()),
                      Tensor::zeros(param.shape(), param.dtype()), 0});
  }
}

AdamW::AdamW(const std::vector<Tensor>& parameters, const AdamWOptions& options)
    : AdamW(number_parameters(parameters), options) {}

void AdamW::step() {
  NoGradGuard no_grad;
  for (ParamState& s : state_) {
    Tensor grad = s.param.grad();
    if (!grad.defined()) continue;
    EFFLOW_CHECK(grad.shape() == s.param.shape() && grad.dtype() == s.param.dtype())
        << "AdamW: gradient of " << s.name << " is " << shape_string(grad.shape()) << ", parameter "
        << shape_string(s.param.shape());
    // State may have been created (or loaded) in another dtype than the parameter now has.
    if (s.exp_avg.dtype() != s.param.dtype()) {
      s.exp_avg = s.exp_avg.to(s.param.dtype());
      s.exp_avg_sq = s.exp_avg_sq.to(s.param.dtype());
    }
    ++s.step;
    dispatch_dtype(s.param.dtype(), [&]<class T>() {
      adamw_update<T>(s.param.data<T>(), grad.data<T>(), s.exp_avg.data<T>(),
                      s.exp_avg_sq.data<T>(), s.param.numel(), options_.lr, options_.beta1,
                      options_.beta2, options_.eps, options_.weight_decay, s.step);
    });
  }
}

void AdamW::zero_grad() {
  for (ParamState& s : state_) s.param.zero_grad();
}

}  // namespace efflow::nn
