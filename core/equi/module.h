// EquiModule: the base of equivariant layers. Each has an input and an output FieldType and
// maps GeometricTensors, asserting the input's type at the boundary (escnn style), so that a
// wrongly wired network fails at its first forward with both types named.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "efflow/equi/field_type.h"
#include "efflow/nn/module.h"
#include "efflow_export.h"

namespace efflow::equi {

class EFFLOW_EXPORT EquiModule : public nn::Module {
 public:
  EquiModule(FieldType in_type, FieldType out_type)
      : in_type_(std::move(in_type)), out_type_(std::move(out_type)) {}
  const FieldType& in_type() const { return in_type_; }
  const FieldType& out_type() const { return out_type_; }

  virtual GeometricTensor forward(const GeometricTensor& x) const = 0;
  GeometricTensor operator()(const GeometricTensor& x) const { return forward(x); }

 protected:
  // Throws UserError unless x carries in_type() (on any channel axis).
  void check_input(const GeometricTensor& x) const;

 private:
  FieldType in_type_;
  FieldType out_type_;
};

// A chain of EquiModules named "0", "1", ...; checks at construction that each output type is
// the next input type.
class EFFLOW_EXPORT EquiSequential : public EquiModule {
 public:
  explicit EquiSequential(std::vector<std::shared_ptr<EquiModule>> layers);
  std::string type_name() const override { return "EquiSequential"; }
  GeometricTensor forward(const GeometricTensor& x) const override;
  size_t size() const { return layers_.size(); }

 private:
  std::vector<std::shared_ptr<EquiModule>> layers_;
};

}  // namespace efflow::equi
