// One training step's loss and gradients, over shards of the batch at once (data parallelism
// on one machine). Two threads splitting each op of the small networks trained here mostly wait
// for each other (1.2x one thread for the main job's network); shards of the batch, each run
// start to finish on its own thread, keep both busy (benchmarks/results/policy.md).
#pragma once

#include "efflow/policy/policy.h"

namespace efflow {

// Computes the policy's loss on the batch and adds its gradients to the parameters' grad().
// shards == 1: policy.loss(observations, actions, rng) and backward(), nothing else.
// shards > 1: the batch is cut into `shards` contiguous parts (sizes differing by at most one),
// each part's loss and backward pass run on their own thread (at most num_threads() at once),
// each drawing its noise from its own fork of `rng` (forked here in shard order). Every part's
// loss is weighted by its share of the batch, so the returned total and terms are the batch
// means and the summed gradients those of the whole batch; the parts' gradients are added in
// shard order. The ops inside a part run on one thread, so the result depends on `shards` but not
// on the number of threads. The policy's components must allow concurrent loss() calls (the
// built-in ones do). Every part sees the same `progress`.
EFFLOW_EXPORT LossTerms loss_and_gradients(const Policy& policy, const TensorDict& observations,
                                           const Tensor& actions, int64_t shards, Rng& rng,
                                           const TrainingProgress& progress = {});

}  // namespace efflow
