#include "efflow/tensor/autograd.h"

#include <unordered_map>
#include <unordered_set>

#include "efflow/tensor/ops.h"
#include "efflow/tensor/tensor_impl.h"

namespace efflow {
namespace {
thread_local bool g_grad_mode = true;
thread_local LeafGradients* g_leaf_capture = nullptr;

// Adds g to the leaf's grad() (out of place: g may be shared).
void add_to_grad(const Tensor& leaf, const Tensor& g) {
  TensorImpl* impl = leaf.impl();
  impl->grad = (impl->grad ? add(Tensor(impl->grad), g) : g).impl_ptr();
}
}  // namespace

bool grad_mode_enabled() { return g_grad_mode; }
NoGradGuard::NoGradGuard() : previous_(g_grad_mode) { g_grad_mode = false; }
NoGradGuard::~NoGradGuard() { g_grad_mode = previous_; }

LeafGradientCapture::LeafGradientCapture(LeafGradients& target) {
  EFFLOW_CHECK(g_leaf_capture == nullptr) << "LeafGradientCapture: one is already active here";
  g_leaf_capture = &target;
}
LeafGradientCapture::~LeafGradientCapture() { g_leaf_capture = nullptr; }

void LeafGradients::accumulate(const Tensor& leaf, const Tensor& grad) {
  auto [it, inserted] = index_.try_emplace(leaf.impl(), entries_.size());
  if (inserted) {
    entries_.emplace_back(leaf, grad);
  } else {
    Tensor& held = entries_[it->second].second;
    held = efflow::add(held, grad);  // out of place: grad may be shared
  }
}

void LeafGradients::add_to_leaves() const {
  NoGradGuard no_grad;
  for (const auto& [leaf, grad] : entries_) add_to_grad(leaf, grad);
}

bool needs_grad(std::initializer_list<const Tensor*> inputs) {
  if (!g_grad_mode) return false;
  for (const Tensor* t : inputs) {
    if (t->defined() && t->requires_grad()) return true;
  }
  return false;
}

bool needs_grad(std::span<const Tensor> inputs) {
  if (!g_grad_mode) return false;
  for (const Tensor& t : inputs) {
    if (t.defined() && t.requires_grad()) return true;
  }
  return false;
}

void record(Tensor& output, std::vector<Tensor> inputs, BackwardFn backward, const char* op_name) {
  TensorImpl* impl = output.impl();
  auto node = std::allocate_shared<AutogradNode>(PoolAllocator<AutogradNode>());
  node->inputs = std::move(inputs);
  node->backward = std::move(backward);
  node->op_name = op_name;
  impl->grad_fn = std::move(node);
  impl->requires_grad = true;
}

Tensor sum_to_shape(const Tensor& grad, const Shape& shape) {
  if (grad.shape() == shape) return grad;
  const int64_t extra = grad.dim() - static_cast<int64_t>(shape.size());
  EFFLOW_CHECK(extra >= 0) << "sum_to_shape: " << shape_string(grad.shape()) << " -> "
                           << shape_string(shape);
  std::vector<int64_t> axes;
  for (int64_t i = 0; i < grad.dim(); ++i) {
    if (i < extra || (shape[i - extra] == 1 && grad.size(i) != 1)) axes.push_back(i);
  }
  Tensor reduced = axes.empty() ? grad : sum(grad, axes, /*keepdim=*/true);
  return reshape(reduced, shape);
}

namespace {

// Orders the non-leaf tensors reachable from `root` so that every tensor comes before the
// inputs of its node (reverse post-order of an explicit-stack DFS: no recursion limit).
std::vector<TensorImpl*> topological_order(TensorImpl* root) {
  std::vector<TensorImpl*> post_order;
  std::unordered_set<TensorImpl*> visited;
  struct Frame {
    TensorImpl* impl;
    size_t next_input;
  };
  std::vector<Frame> stack;
  stack.push_back({root, 0});
  visited.insert(root);
  while (!stack.empty()) {
    Frame& frame = stack.back();
    AutogradNode* node = frame.impl->grad_fn.get();
    if (node && frame.next_input < node->inputs.size()) {
      TensorImpl* child = node->inputs[frame.next_input++].impl();
      if (child && child->requires_grad && child->grad_fn && visited.insert(child).second) {
        stack.push_back({child, 0});
      }
      continue;
    }
    post_order.push_back(frame.impl);
    stack.pop_back();
  }
  return {post_order.rbegin(), post_order.rend()};
}

// Gradients waiting for their tensor's turn. The entry holds the tensor itself: once the
// node that consumed it is freed, nothing else may keep it (and its own node) alive.
struct PendingGrad {
  std::shared_ptr<TensorImpl> tensor;
  Tensor grad;
};
using PendingGrads = std::unordered_map<TensorImpl*, PendingGrad>;

void accumulate(PendingGrads& pending, const Tensor& target, const Tensor& g) {
  auto [it, inserted] = pending.try_emplace(target.impl(), PendingGrad{target.impl_ptr(), g});
  if (!inserted) it->second.grad = add(it->second.grad, g);  // out of place: g may be shared
}

// A leaf's share of a backward pass: into its grad(), or into this thread's capture.
void add_leaf_grad(const Tensor& leaf, const Tensor& g) {
  if (g_leaf_capture) {
    g_leaf_capture->accumulate(leaf, g);
  } else {
    add_to_grad(leaf, g);
  }
}

}  // namespace

void Tensor::backward() const {
  EFFLOW_CHECK(numel() == 1) << "backward() without a seed needs a single-element tensor, got "
                             << shape_string(shape());
  backward(Tensor::ones(shape(), dtype()));
}

void Tensor::backward(const Tensor& seed) const {
  EFFLOW_CHECK(requires_grad()) << "backward() of a tensor that does not require grad";
  EFFLOW_CHECK(seed.shape() == shape()) << "backward: seed shape " << shape_string(seed.shape())
                                        << " for tensor " << shape_string(shape());
  NoGradGuard no_grad;
  TensorImpl* root = impl_.get();
  if (!root->grad_fn) {  // a leaf: its gradient is the seed
    add_leaf_grad(*this, seed);
    return;
  }
  std::vector<TensorImpl*> order = topological_order(root);
  PendingGrads pending;  // gradients of non-leaf tensors
  pending.emplace(root, PendingGrad{impl_, seed});
  for (TensorImpl* impl : order) {
    auto it = pending.find(impl);
    if (it == pending.end()) continue;  // no gradient flowed here
    const std::shared_ptr<TensorImpl> keep_alive = std::move(it->second.tensor);
    Tensor g = std::move(it->second.grad);
    pending.erase(it);
    std::shared_ptr<AutogradNode> node = std::move(impl->grad_fn);  // frees the graph as we go
    Grads grads = node->backward(g);
    EFFLOW_CHECK(grads.size() == node->inputs.size())
        << node->op_name << ": backward returned " << grads.size() << " gradients for "
        << node->inputs.size() << " inputs";
    for (size_t i = 0; i < grads.size(); ++i) {
      const Tensor& input = node->inputs[i];
      if (!grads[i].defined() || !input.defined() || !input.requires_grad()) continue;
      EFFLOW_CHECK(grads[i].shape() == input.shape())
          << node->op_name << ": gradient " << shape_string(grads[i].shape()) << " for input " << i
          << " of shape " << shape_string(input.shape());
      TensorImpl* target = input.impl();
      if (target->grad_fn) {
        accumulate(pending, input, grads[i]);
      } else {
        add_leaf_grad(input, grads[i]);
      }
    }
  }
}

}  // namespace efflow
