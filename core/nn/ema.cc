#include "efflow/nn/ema.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "efflow/tensor/autograd.h"
#include "efflow/tensor/tensor_impl.h"
#include "efflow/tensor/threads.h"

namespace efflow::nn {
namespace {
void check_same_layout(const NamedTensors& a, const NamedTensors& b, const char* what) {
  EFFLOW_CHECK(a.size() == b.size())
      << "EMA: " << what << " count differs: " << a.size() << " vs " << b.size();
  for (size_t i = 0; i < a.size(); ++i)
    EFFLOW_CHECK(a[i].first == b[i].first && a[i].second.shape() == b[i].second.shape())
        << "EMA: " << what << " " << a[i].first << " " << shape_string(a[i].second.shape())
        << " vs " << b[i].first << " " << shape_string(b[i].second.shape());
}

void copy_converting(Tensor& dst, const Tensor& src) {
  dst.copy_(src.dtype() == dst.dtype() ? src : src.detach().to(dst.dtype()));
}
}  // namespace

EmaModel::EmaModel(std::shared_ptr<Module> averaged, const Module& source,
                   const EmaOptions& options)
    : averaged_(std::move(averaged)), options_(options) {
  EFFLOW_CHECK(averaged_ != nullptr) << "EMA needs a model";
  NoGradGuard no_grad;
  NamedTensors dst = averaged_->state_dict(), src = source.state_dict();
  check_same_layout(dst, src, "state");
  for (size_t i = 0; i < dst.size(); ++i) copy_converting(dst[i].second, src[i].second);
  // The average is never trained itself.
  for (auto& [_, p] : averaged_->named_parameters()) p.zero_grad();
  averaged_->eval();
}

double EmaModel::decay_at(int64_t optimization_step) const {
  const int64_t step = std::max<int64_t>(0, optimization_step - options_.update_after_step - 1);
  if (step <= 0) return 0.0;
  const double value =
      1.0 - std::pow(1.0 + static_cast<double>(step) / options_.inv_gamma, -options_.power);
  return std::max(options_.min_value, std::min(value, options_.max_value));
}

void EmaModel::update(const Module& model) {
  NoGradGuard no_grad;
  const double decay = decay_at(optimization_step_);
  NamedTensors dst = averaged_->named_parameters(), src = model.named_parameters();
  check_same_layout(dst, src, "parameter");
  for (size_t i = 0; i < dst.size(); ++i) {
    Tensor& ema = dst[i].second;
    const Tensor& param = src[i].second;
    if (!param.requires_grad()) {
      copy_converting(ema, param);
      continue;
    }
    Tensor p = param.dtype() == ema.dtype() ? param : param.detach().to(ema.dtype());
    dispatch_dtype(ema.dtype(), [&]<class T>() {
      using Array = Eigen::Array<T, Eigen::Dynamic, 1>;
      T* e = ema.data<T>();
      const T* x = p.data<T>();
      const T d = static_cast<T>(decay), one_minus_d = static_cast<T>(1.0 - decay);
      parallel_for(ema.numel(), 1 << 15, [&](int64_t begin, int64_t end) {
        Eigen::Map<Array> E(e + begin, end - begin);
        Eigen::Map<const Array> X(x + begin, end - begin);
        E = E * d + X * one_minus_d;
      });
    });
  }
  NamedTensors dst_buffers = averaged_->named_buffers(), src_buffers = model.named_buffers();
  check_same_layout(dst_buffers, src_buffers, "buffer");
  for (size_t i = 0; i < dst_buffers.size(); ++i)
    copy_converting(dst_buffers[i].second, src_buffers[i].second);
  last_decay_ = decay;
  ++optimization_step_;
}

}  // namespace efflow::nn
