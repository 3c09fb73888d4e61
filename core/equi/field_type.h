// Field types and typed tensors (escnn's FieldType / GeometricTensor).
//
// A FieldType is a direct sum of representations of one CyclicGroup, e.g. 4 irrep1 + 2 trivial
// for a robot action or 64 regular for a hidden feature. Its channels are the fields'
// components in order, each field contiguous. A GeometricTensor is a Tensor together with the
// FieldType of one of its axes (the channel axis), so that types travel with data and every
// equivariant module can assert what it receives. Layouts used in efflow:
//   state features [B, C] and sequences [B, T, C]: channel axis last
//   images [B, C, H, W]: channel axis 1
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "efflow/equi/group.h"
#include "efflow/tensor/tensor.h"
#include "efflow_export.h"

namespace efflow::equi {

class EFFLOW_EXPORT FieldType {
 public:
  FieldType(const CyclicGroup& group, std::vector<Representation> representations);
  // `count` copies of one representation.
  static FieldType repeated(const Representation& representation, int64_t count);
  static FieldType regular(const CyclicGroup& group, int64_t count) {
    return repeated(Representation::regular(group), count);
  }
  static FieldType trivial(const CyclicGroup& group, int64_t count) {
    return repeated(Representation::trivial(group), count);
  }

  const CyclicGroup& group() const { return group_; }
  const std::vector<Representation>& representations() const { return fields_->representations; }
  int64_t num_fields() const { return static_cast<int64_t>(fields_->representations.size()); }
  int64_t size() const { return fields_->size; }  // number of channels
  int64_t field_offset(int64_t field) const { return fields_->offsets.at(field); }
  // True when every field is trivial or regular: the types on which pointwise nonlinearities,
  // group pooling and GroupNorm are equivariant (they only see permutations of channels).
  bool is_permutation_type() const;
  bool all_regular() const;

  // The block-diagonal representation matrix rho(g), size() x size(), in double.
  Eigen::MatrixXd matrix(int g) const;
  // "C8[4 irrep1 + 2 trivial]", runs of equal representations merged.
  std::string name() const;

  // The direct sum (fields of this type first, then those of `other`).
  FieldType operator+(const FieldType& other) const;
  bool operator==(const FieldType& other) const {
    return group_ == other.group_ &&
           (fields_ == other.fields_ || fields_->representations == other.fields_->representations);
  }
  bool operator!=(const FieldType& other) const { return !(*this == other); }

 private:
  // Immutable and shared: a typed tensor carries its type through every op, and copying it is
  // then a reference count, not two allocations.
  struct Fields {
    std::vector<Representation> representations;
    std::vector<int64_t> offsets;
    int64_t size = 0;
  };
  CyclicGroup group_;
  std::shared_ptr<const Fields> fields_;
};

// rho(g) applied along `channel_axis` of x (differentiable; any dtype). x.size(channel_axis)
// must equal type.size().
EFFLOW_EXPORT Tensor act_on_channels(const Tensor& x, const FieldType& type, int g,
                                     int64_t channel_axis);

class EFFLOW_EXPORT GeometricTensor {
 public:
  // Throws UserError when the channel axis does not have type.size() entries.
  GeometricTensor(Tensor tensor, FieldType type, int64_t channel_axis = -1);

  const Tensor& tensor() const { return tensor_; }
  const FieldType& type() const { return type_; }
  int64_t channel_axis() const { return channel_axis_; }  // non-negative
  const Shape& shape() const { return tensor_.shape(); }

  // The channel action of g only (what a rotation does to state vectors; images also need a
  // spatial rotation, see image_rotation.h).
  GeometricTensor transform_channels(int g) const;
  // Throws UserError naming `where` unless this tensor has exactly `expected` on the channel
  // axis `expected_axis` (negative counts from the end).
  // (`where` is a view: a call that passes builds no string.)
  void expect(const FieldType& expected, int64_t expected_axis, std::string_view where) const;

 private:
  Tensor tensor_;
  FieldType type_;
  int64_t channel_axis_;
};

// a + b for tensors of one field type on one channel axis (residual connections); throws
// UserError naming both types otherwise.
EFFLOW_EXPORT GeometricTensor add(const GeometricTensor& a, const GeometricTensor& b);
// The direct sum along the shared channel axis: channels concatenated, types summed (fusing
// image features with proprioception before an EquiLinear). Other dims must match.
EFFLOW_EXPORT GeometricTensor concat_fields(const std::vector<GeometricTensor>& parts);

}  // namespace efflow::equi
