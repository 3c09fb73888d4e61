#include "efflow/equi/field_type.h"

#include <sstream>

#include "efflow/tensor/ops.h"

namespace efflow::equi {

namespace {

int64_t normalized_axis(int64_t axis, int64_t dims, const char* what) {
  const int64_t a = axis < 0 ? axis + dims : axis;
  if (a < 0 || a >= dims) {
    throw UserError(std::string(what) + ": channel axis " + std::to_string(axis) +
                    " out of range for a tensor with " + std::to_string(dims) + " dims");
  }
  return a;
}

}  // namespace

FieldType::FieldType(const CyclicGroup& group, std::vector<Representation> representations)
    : group_(group) {
  auto fields = std::make_shared<Fields>();
  fields->representations = std::move(representations);
  fields->offsets.reserve(fields->representations.size());
  for (const Representation& rep : fields->representations) {
    if (!(rep.group() == group_)) {
      throw UserError("field type of " + group_.name() + " given a representation of " +
                      rep.group().name());
    }
    fields->offsets.push_back(fields->size);
    fields->size += rep.size();
  }
  fields_ = std::move(fields);
}

FieldType FieldType::repeated(const Representation& representation, int64_t count) {
  EFFLOW_CHECK(count >= 0) << "field count " << count;
  // Forward passes type their outputs with the same few repeated types at every call: each is
  // built once per thread and then shared (a copy is a reference count, not an allocation).
  struct Made {
    Representation representation;
    int64_t count;
    FieldType type;
  };
  thread_local std::vector<Made> made;
  for (const Made& m : made) {
    if (m.count == count && m.representation == representation) return m.type;
  }
  FieldType type(representation.group(),
                 std::vector<Representation>(static_cast<size_t>(count), representation));
  if (made.size() < 256) made.push_back({representation, count, type});
  return type;
}

bool FieldType::is_permutation_type() const {
  for (const Representation& rep : fields_->representations) {
    if (!rep.is_trivial() && !rep.is_regular()) return false;
  }
  return true;
}

bool FieldType::all_regular() const {
  for (const Representation& rep : fields_->representations) {
    if (!rep.is_regular()) return false;
  }
  return true;
}

Eigen::MatrixXd FieldType::matrix(int g) const {
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(size(), size());
  for (size_t i = 0; i < fields_->representations.size(); ++i) {
    const int d = fields_->representations[i].size();
    m.block(fields_->offsets[i], fields_->offsets[i], d, d) = fields_->representations[i].matrix(g);
  }
  return m;
}

std::string FieldType::name() const {
  std::ostringstream out;
  out << group_.name() << "[";
  size_t i = 0;
  bool first = true;
  while (i < fields_->representations.size()) {
    size_t j = i;
    while (j < fields_->representations.size() &&
           fields_->representations[j] == fields_->representations[i])
      ++j;
    out << (first ? "" : " + ") << (j - i) << " " << fields_->representations[i].name();
    first = false;
    i = j;
  }
  out << "]";
  return out.str();
}

FieldType FieldType::operator+(const FieldType& other) const {
  if (!(group_ == other.group_)) {
    throw UserError("direct sum of field types of different groups: " + name() + " and " +
                    other.name());
  }
  std::vector<Representation> reps = fields_->representations;
  reps.insert(reps.end(), other.fields_->representations.begin(),
              other.fields_->representations.end());
  return FieldType(group_, std::move(reps));
}

Tensor act_on_channels(const Tensor& x, const FieldType& type, int g, int64_t channel_axis) {
  const int64_t axis = normalized_axis(channel_axis, x.dim(), "act_on_channels");
  EFFLOW_CHECK(x.size(axis) == type.size())
      << "act_on_channels: axis " << axis << " has " << x.size(axis) << " channels, type "
      << type.name() << " has " << type.size();
  // y = x rho^T along the channel axis (channels moved last for the GEMM).
  const Eigen::MatrixXd rho = type.matrix(g);
  const int64_t n = type.size();
  std::vector<double> rho_t(static_cast<size_t>(n * n));
  for (int64_t i = 0; i < n; ++i) {
    for (int64_t j = 0; j < n; ++j) rho_t[i * n + j] = rho(j, i);
  }
  Tensor m = Tensor::from_vector({n, n}, std::span<const double>(rho_t));
  if (x.dtype() != DType::kFloat64) m = m.to(x.dtype());
  const int64_t last = x.dim() - 1;
  if (axis == last) return matmul(x, m);
  Tensor moved = transpose(x, axis, last);
  return transpose(matmul(moved, m), axis, last);
}

GeometricTensor::GeometricTensor(Tensor tensor, FieldType type, int64_t channel_axis)
    : tensor_(std::move(tensor)), type_(std::move(type)) {
  if (!tensor_.defined()) throw UserError("GeometricTensor of an undefined tensor");
  channel_axis_ = normalized_axis(channel_axis, tensor_.dim(), "GeometricTensor");
  if (tensor_.size(channel_axis_) != type_.size()) {
    throw UserError("GeometricTensor: tensor " + shape_string(tensor_.shape()) + " has " +
                    std::to_string(tensor_.size(channel_axis_)) + " channels on axis " +
                    std::to_string(channel_axis_) + ", field type " + type_.name() + " needs " +
                    std::to_string(type_.size()));
  }
}

GeometricTensor GeometricTensor::transform_channels(int g) const {
  return GeometricTensor(act_on_channels(tensor_, type_, g, channel_axis_), type_, channel_axis_);
}

void GeometricTensor::expect(const FieldType& expected, int64_t expected_axis,
                             std::string_view where) const {
  const int64_t axis = expected_axis < 0 ? expected_axis + tensor_.dim() : expected_axis;
  if (type_ != expected || axis != channel_axis_) {
    throw UserError(std::string(where) + ": expected field type " + expected.name() + " on axis " +
                    std::to_string(axis) + ", got " + type_.name() + " on axis " +
                    std::to_string(channel_axis_) + " (tensor " + shape_string(tensor_.shape()) +
                    ")");
  }
}

GeometricTensor add(const GeometricTensor& a, const GeometricTensor& b) {
  if (a.type() != b.type() || a.channel_axis() != b.channel_axis()) {
    throw UserError("add: field types differ: " + a.type().name() + " on axis " +
                    std::to_string(a.channel_axis()) + " and " + b.type().name() + " on axis " +
                    std::to_string(b.channel_axis()));
  }
  return GeometricTensor(a.tensor() + b.tensor(), a.type(), a.channel_axis());
}

GeometricTensor concat_fields(const std::vector<GeometricTensor>& parts) {
  if (parts.empty()) throw UserError("concat_fields: no parts");
  FieldType type = parts[0].type();
  std::vector<Tensor> tensors = {parts[0].tensor()};
  for (size_t i = 1; i < parts.size(); ++i) {
    if (parts[i].channel_axis() != parts[0].channel_axis()) {
      throw UserError("concat_fields: part " + std::to_string(i) + " has its channels on axis " +
                      std::to_string(parts[i].channel_axis()) + ", part 0 on axis " +
                      std::to_string(parts[0].channel_axis()));
    }
    type = type + parts[i].type();
    tensors.push_back(parts[i].tensor());
  }
  return GeometricTensor(concat(tensors, parts[0].channel_axis()), type, parts[0].channel_axis());
}

}  // namespace efflow::equi
