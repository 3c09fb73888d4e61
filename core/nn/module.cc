#include "efflow/nn/module.h"

#include <sstream>

#include "efflow/tensor/tensor_impl.h"

namespace efflow::nn {

Module::~Module() = default;

void Module::check_new_name(const std::string& name) const {
  EFFLOW_CHECK(!name.empty() && name.find('.') == std::string::npos &&
               name.find('/') == std::string::npos)
      << type_name() << ": bad member name '" << name << "'";
  auto taken = [&](const auto& list) {
    for (const auto& [n, _] : list)
      if (n == name) return true;
    return false;
  };
  EFFLOW_CHECK(!taken(parameters_) && !taken(buffers_) && !taken(children_))
      << type_name() << ": name '" << name << "' registered twice";
}

Tensor Module::register_parameter(const std::string& name, Tensor value) {
  check_new_name(name);
  EFFLOW_CHECK(value.defined()) << "parameter '" << name << "' is undefined";
  value.set_requires_grad(true);
  parameters_.emplace_back(name, value);
  return value;
}

Tensor Module::register_buffer(const std::string& name, Tensor value) {
  check_new_name(name);
  EFFLOW_CHECK(value.defined()) << "buffer '" << name << "' is undefined";
  buffers_.emplace_back(name, value);
  return value;
}

void Module::add_child(const std::string& name, std::shared_ptr<Module> child) {
  check_new_name(name);
  EFFLOW_CHECK(child != nullptr) << "child '" << name << "' is null";
  child->train(training_);
  children_.emplace_back(name, std::move(child));
}

void Module::collect(const std::string& prefix, bool parameters, NamedTensors& out) const {
  for (const auto& [name, tensor] : parameters ? parameters_ : buffers_)
    out.emplace_back(prefix + name, tensor);
  for (const auto& [name, child] : children_) child->collect(prefix + name + ".", parameters, out);
}

NamedTensors Module::named_parameters() const {
  NamedTensors out;
  collect("", true, out);
  return out;
}

std::vector<Tensor> Module::parameters() const {
  std::vector<Tensor> out;
  for (auto& [_, p] : named_parameters()) out.push_back(p);
  return out;
}

NamedTensors Module::named_buffers() const {
  NamedTensors out;
  collect("", false, out);
  return out;
}

NamedTensors Module::state_dict() const {
  NamedTensors out = named_parameters();
  collect("", false, out);
  return out;
}

Tensor Module::find_tensor(const std::string& dotted_name) const {
  for (auto& [name, tensor] : state_dict())
    if (name == dotted_name) return tensor;
  throw UserError(type_name() + " has no parameter or buffer named '" + dotted_name + "'");
}

int64_t Module::parameter_count() const {
  int64_t count = 0;
  for (auto& [_, p] : named_parameters()) count += p.numel();
  return count;
}

void Module::train(bool on) {
  training_ = on;
  for (auto& [_, child] : children_) child->train(on);
}

void Module::zero_grad() {
  for (auto& [_, p] : named_parameters()) p.zero_grad();
}

void Module::to(DType dtype) {
  for (auto& [_, t] : state_dict()) {
    if (t.dtype() == dtype) continue;
    // Replace the storage behind the shared TensorImpl so every handle (the registry's and
    // the layer's) sees the converted values.
    Tensor converted = t.detach().to(dtype);
    TensorImpl* impl = t.impl();
    impl->dtype = dtype;
    impl->storage = converted.impl()->storage;
    impl->grad.reset();
  }
}

std::string Module::summary() const {
  std::ostringstream out;
  for (auto& [name, p] : named_parameters()) out << name << " " << shape_string(p.shape()) << "\n";
  out << type_name() << ": " << parameter_count() << " parameters\n";
  return out.str();
}

}  // namespace efflow::nn
