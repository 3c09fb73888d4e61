// core/nn: neural-network layers, initialisation, optimisers and checkpoints on top of
// core/tensor. Depends on core/tensor only (and, privately, on HDF5 for serialize.cc).
//
// Module is the base of every layer: it owns named parameters and buffers in registration
// order and child modules, and names them hierarchically the way PyTorch's state_dict does
// ("down_modules.0.0.blocks.0.block.0.weight"), so that weights trained in PyTorch load by name.
// Layers keep their parameters as Tensor handles that share storage with the registry, so an
// optimiser or a checkpoint that updates the registered tensors in place updates the layer.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "efflow/tensor/tensor.h"
#include "efflow_export.h"

namespace efflow::nn {

using NamedTensors = std::vector<std::pair<std::string, Tensor>>;

class EFFLOW_EXPORT Module {
 public:
  Module() = default;
  virtual ~Module();
  Module(const Module&) = delete;
  Module& operator=(const Module&) = delete;

  // A short class name for messages and printing ("Linear", "ConditionalUnet1D").
  virtual std::string type_name() const = 0;

  // --- the tree ---
  // Parameters, buffers and children of this module and all below it, in registration order
  // (own parameters first, then each child's, depth first), with dotted names.
  NamedTensors named_parameters() const;
  std::vector<Tensor> parameters() const;
  NamedTensors named_buffers() const;
  // Parameters then buffers, as PyTorch's state_dict (which checkpoints hold).
  NamedTensors state_dict() const;
  const std::vector<std::pair<std::string, std::shared_ptr<Module>>>& named_children() const {
    return children_;
  }
  // Finds a parameter or buffer by its dotted name; throws UserError naming it when absent.
  Tensor find_tensor(const std::string& dotted_name) const;
  int64_t parameter_count() const;

  // --- mode ---
  // train(true) / eval() set the mode of this module and every module below it.
  void train(bool on = true);
  void eval() { train(false); }
  bool is_training() const { return training_; }

  // Drops the gradients of all parameters (PyTorch's zero_grad(set_to_none=True)).
  void zero_grad();
  // Converts every parameter and buffer to `dtype` in place (handles held by layers follow).
  // Used to run a float32 model in float64 for golden and gradient checks. Drops gradients.
  void to(DType dtype);
  // One line per parameter: name, shape; then the total. For logs and `efflow` commands.
  std::string summary() const;

 protected:
  // Registers a parameter (requires_grad set) and returns the handle the layer keeps.
  Tensor register_parameter(const std::string& name, Tensor value);
  // Registers a state tensor that is saved but not trained (no gradient).
  Tensor register_buffer(const std::string& name, Tensor value);
  // Registers a child; returns it so a constructor can keep a typed pointer.
  template <class M>
  std::shared_ptr<M> register_module(const std::string& name, std::shared_ptr<M> module) {
    add_child(name, module);
    return module;
  }
  template <class M>
  std::shared_ptr<M> register_module(const std::string& name, std::unique_ptr<M> module) {
    return register_module(name, std::shared_ptr<M>(std::move(module)));
  }

 private:
  void add_child(const std::string& name, std::shared_ptr<Module> child);
  void check_new_name(const std::string& name) const;
  void collect(const std::string& prefix, bool parameters, NamedTensors& out) const;

  NamedTensors parameters_;
  NamedTensors buffers_;
  std::vector<std::pair<std::string, std::shared_ptr<Module>>> children_;
  bool training_ = true;
};

// A module with one tensor in and one out: what Sequential chains.
class EFFLOW_EXPORT UnaryModule : public Module {
 public:
  virtual Tensor forward(const Tensor& x) const = 0;
  Tensor operator()(const Tensor& x) const { return forward(x); }
};

}  // namespace efflow::nn
