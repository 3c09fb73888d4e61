#include "efflow/train/data_parallel.h"

#include <algorithm>
#include <exception>
#include <vector>

#include "efflow/base/error.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"
#include "efflow/tensor/threads.h"

namespace efflow {
namespace {

struct Shard {
  int64_t begin = 0, end = 0;
  double share = 0;  // of the batch: the weight of this part's loss
  Rng rng;
  LossTerms loss;
  LeafGradients grads;
  std::exception_ptr error;
};

// The part's loss (weighted by its share of the batch) and its backward pass into part.grads.
void run_shard(const Policy& policy, const TensorDict& observations, const Tensor& actions,
               const TrainingProgress& progress, Shard& part) {
  TensorDict rows;
  for (const auto& [key, x] : observations) rows[key] = slice(x, 0, part.begin, part.end);
  const Tensor part_actions = slice(actions, 0, part.begin, part.end);
  LeafGradientCapture capture(part.grads);
  part.loss = policy.loss(rows, part_actions, part.rng, progress);
  part.loss.total.backward(
      mul_scalar(Tensor::ones(part.loss.total.shape(), part.loss.total.dtype()), part.share));
}

}  // namespace

LossTerms loss_and_gradients(const Policy& policy, const TensorDict& observations,
                             const Tensor& actions, int64_t shards, Rng& rng,
                             const TrainingProgress& progress) {
  EFFLOW_CHECK(shards >= 1) << "loss_and_gradients: " << shards << " shards";
  if (shards == 1) {
    LossTerms loss = policy.loss(observations, actions, rng, progress);
    loss.total.backward();
    return loss;
  }
  const int64_t batch = actions.size(0);
  EFFLOW_CHECK(shards <= batch) << "loss_and_gradients: " << shards << " shards of a batch of "
                                << batch;
  std::vector<Shard> parts(static_cast<size_t>(shards));
  for (int64_t k = 0; k < shards; ++k) {
    parts[k].begin = batch * k / shards;
    parts[k].end = batch * (k + 1) / shards;
    parts[k].share =
        static_cast<double>(parts[k].end - parts[k].begin) / static_cast<double>(batch);
    parts[k].rng = rng.fork();
  }
  // Inside a shard the engine's loops run serially (and Eigen's GEMM is single-threaded), so
  // every part is computed the same way on any number of threads; a shard goes to whichever
  // thread is free.
  parallel_tasks(shards, num_threads(), [&](int64_t k) {
    try {
      run_shard(policy, observations, actions, progress, parts[k]);
    } catch (...) {
      parts[k].error = std::current_exception();
    }
  });
  for (const Shard& part : parts) {
    if (part.error) std::rethrow_exception(part.error);
  }

  NoGradGuard no_grad;
  for (const Shard& part : parts) part.grads.add_to_leaves();
  // The batch means: the parts' totals and terms weighted by their shares, in shard order.
  LossTerms total;
  total.total = mul_scalar(parts[0].loss.total.detach(), parts[0].share);
  for (const auto& [name, term] : parts[0].loss.terms) {
    total.terms.emplace_back(name, mul_scalar(term.detach(), parts[0].share));
  }
  for (size_t k = 1; k < parts.size(); ++k) {
    const Shard& part = parts[k];
    total.total = add(total.total, mul_scalar(part.loss.total.detach(), part.share));
    EFFLOW_CHECK(part.loss.terms.size() == total.terms.size())
        << "loss_and_gradients: the objective returned different terms for two shards";
    for (size_t i = 0; i < total.terms.size(); ++i) {
      EFFLOW_CHECK(part.loss.terms[i].first == total.terms[i].first)
          << "loss_and_gradients: term '" << part.loss.terms[i].first << "' where shard 0 has '"
          << total.terms[i].first << "'";
      total.terms[i].second =
          add(total.terms[i].second, mul_scalar(part.loss.terms[i].second.detach(), part.share));
    }
  }
  return total;
}

}  // namespace efflow
