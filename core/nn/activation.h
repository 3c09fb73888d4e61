// Activations as modules, so they can sit in a Sequential (and in names, as in PyTorch:
// an activation occupies an index of a Sequential but owns no parameters).
#pragma once

#include "efflow/nn/module.h"

namespace efflow::nn {

class EFFLOW_EXPORT Identity : public UnaryModule {
 public:
  std::string type_name() const override { return "Identity"; }
  Tensor forward(const Tensor& x) const override { return x; }
};

class EFFLOW_EXPORT ReLU : public UnaryModule {
 public:
  std::string type_name() const override { return "ReLU"; }
  Tensor forward(const Tensor& x) const override;
};

// x * tanh(softplus(x)): the activation of Diffusion Policy's UNet.
class EFFLOW_EXPORT Mish : public UnaryModule {
 public:
  std::string type_name() const override { return "Mish"; }
  Tensor forward(const Tensor& x) const override;
};

class EFFLOW_EXPORT SiLU : public UnaryModule {
 public:
  std::string type_name() const override { return "SiLU"; }
  Tensor forward(const Tensor& x) const override;
};

class EFFLOW_EXPORT Tanh : public UnaryModule {
 public:
  std::string type_name() const override { return "Tanh"; }
  Tensor forward(const Tensor& x) const override;
};

class EFFLOW_EXPORT Sigmoid : public UnaryModule {
 public:
  std::string type_name() const override { return "Sigmoid"; }
  Tensor forward(const Tensor& x) const override;
};

class EFFLOW_EXPORT Softplus : public UnaryModule {
 public:
  std::string type_name() const override { return "Softplus"; }
  Tensor forward(const Tensor& x) const override;
};

}  // namespace efflow::nn
