#include "efflow/equi/module.h"

namespace efflow::equi {

void EquiModule::check_input(const GeometricTensor& x) const {
  if (x.type() != in_type_) {
    throw UserError(type_name() + ": input field type " + x.type().name() + " (tensor " +
                    shape_string(x.shape()) + "), expected " + in_type_.name());
  }
}

namespace {
const FieldType& first_in(const std::vector<std::shared_ptr<EquiModule>>& layers) {
  if (layers.empty()) throw UserError("EquiSequential needs at least one layer");
  return layers.front()->in_type();
}
const FieldType& last_out(const std::vector<std::shared_ptr<EquiModule>>& layers) {
  if (layers.empty()) throw UserError("EquiSequential needs at least one layer");
  return layers.back()->out_type();
}
}  // namespace

EquiSequential::EquiSequential(std::vector<std::shared_ptr<EquiModule>> layers)
    : EquiModule(first_in(layers), last_out(layers)), layers_(std::move(layers)) {
  for (size_t i = 0; i < layers_.size(); ++i) {
    if (i > 0 && layers_[i]->in_type() != layers_[i - 1]->out_type()) {
      throw UserError("EquiSequential: layer " + std::to_string(i) + " (" +
                      layers_[i]->type_name() + ") takes " + layers_[i]->in_type().name() +
                      " but layer " + std::to_string(i - 1) + " gives " +
                      layers_[i - 1]->out_type().name());
    }
    register_module(std::to_string(i), layers_[i]);
  }
}

GeometricTensor EquiSequential::forward(const GeometricTensor& x) const {
  check_input(x);
  GeometricTensor y = x;
  for (const auto& layer : layers_) y = layer->forward(y);
  return y;
}

}  // namespace efflow::equi
