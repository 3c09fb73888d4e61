// Grad mode and the pieces an op needs to record itself for reverse-mode autodiff.
//
// Writing a differentiable op (see ops_elementwise.cc for many examples):
//   Tensor out = ...compute eagerly...;
//   if (needs_grad({a, b})) {
//     record(out, {a, b}, [a, b](const Tensor& g) -> Grads { return {g * b, g * a}; });
//   }
// The closure returns one gradient per input (an undefined Tensor where none is needed, e.g.
// when !a.requires_grad()). Backward closures run with grad mode off, so they may call ops.
#pragma once

#include <functional>
#include <span>
#include <unordered_map>
#include <utility>
#include <vector>

#include "efflow/tensor/tensor.h"

namespace efflow {

// True while operations record autodiff graphs (thread-local; on by default).
EFFLOW_EXPORT bool grad_mode_enabled();

// Turns graph recording off for its lifetime: inference, optimizer updates, EMA.
class EFFLOW_EXPORT NoGradGuard {
 public:
  NoGradGuard();
  ~NoGradGuard();
  NoGradGuard(const NoGradGuard&) = delete;
  NoGradGuard& operator=(const NoGradGuard&) = delete;

 private:
  bool previous_;
};

using Grads = std::vector<Tensor>;
using BackwardFn = std::function<Grads(const Tensor& grad_output)>;

struct AutogradNode {
  std::vector<Tensor> inputs;
  BackwardFn backward;
  const char* op_name = "";
};

// True when grad mode is on and any defined input requires a gradient.
EFFLOW_EXPORT bool needs_grad(std::initializer_list<const Tensor*> inputs);
EFFLOW_EXPORT bool needs_grad(std::span<const Tensor> inputs);
inline bool needs_grad(const Tensor& a) { return needs_grad({&a}); }
inline bool needs_grad(const Tensor& a, const Tensor& b) { return needs_grad({&a, &b}); }
inline bool needs_grad(const Tensor& a, const Tensor& b, const Tensor& c) {
  return needs_grad({&a, &b, &c});
}

// Attaches a backward node to `output` (which then requires grad).
EFFLOW_EXPORT void record(Tensor& output, std::vector<Tensor> inputs, BackwardFn backward,
                          const char* op_name);

// Leaf gradients held aside: while a LeafGradientCapture on this thread points here, the
// backward passes run on the thread add their leaf gradients here instead of to the leaves'
// grad(). Data-parallel training runs one backward pass per shard of a batch, each on its own
// thread, and then adds the shards' gradients to the parameters in shard order, so that the
// sum does not depend on which thread finished first.
class EFFLOW_EXPORT LeafGradients {
 public:
  // What a backward pass under a capture does with a leaf's gradient.
  void accumulate(const Tensor& leaf, const Tensor& grad);
  // Adds the held gradients to the leaves' grad() (call on one thread at a time).
  void add_to_leaves() const;

 private:
  std::vector<std::pair<Tensor, Tensor>> entries_;  // leaf, gradient; in first-reached order
  std::unordered_map<const void*, size_t> index_;   // leaf -> entry
};

// Points this thread's backward passes at `target` for its lifetime (not nestable).
class EFFLOW_EXPORT LeafGradientCapture {
 public:
  explicit LeafGradientCapture(LeafGradients& target);
  ~LeafGradientCapture();
  LeafGradientCapture(const LeafGradientCapture&) = delete;
  LeafGradientCapture& operator=(const LeafGradientCapture&) = delete;
};

// Sums `grad` over broadcast dimensions so that it has `shape` (the inverse of broadcasting).
EFFLOW_EXPORT Tensor sum_to_shape(const Tensor& grad, const Shape& shape);

}  // namespace efflow
