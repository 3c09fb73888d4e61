#include "efflow/equi/equi_linear.h"

#include <cmath>

#include "efflow/tensor/ops.h"

namespace efflow::equi {

Eigen::MatrixXd linear_pair_basis(const Representation& in, const Representation& out) {
  return intertwiner_basis(in, out);
}

std::vector<Tensor> init_coefficients(const BasisExpansion& expansion, int64_t spatial_size,
                                      double entry_variance, Rng& rng) {
  std::vector<Tensor> out;
  for (const BasisExpansion::Block& block : expansion.blocks()) {
    // With an orthonormal basis an entry of sum_i c_i B_i has mean variance
    // var(c) * dim / (entries of one block), so scale var(c) by entries / dim.
    const double entries =
        static_cast<double>(block.out_rep_size) * block.in_rep_size * spatial_size;
    const double stddev = std::sqrt(entry_variance * entries / block.basis_dim);
    std::vector<double> values(static_cast<size_t>(shape_numel(block.coefficient_shape())));
    for (double& v : values) v = stddev * rng.normal();
    out.push_back(Tensor::from_vector(block.coefficient_shape(), std::span<const double>(values))
                      .to(DType::kFloat32));
  }
  return out;
}

namespace {
FieldType one_trivial(const CyclicGroup& group) { return FieldType::trivial(group, 1); }
}  // namespace

EquiLinear::EquiLinear(const FieldType& in_type, const FieldType& out_type, Rng& rng, bool bias)
    : EquiModule(in_type, out_type), weight_expansion_(in_type, out_type, 1, linear_pair_basis) {
  const double fan_in = static_cast<double>(std::max<int64_t>(in_type.size(), 1));
  std::vector<Tensor> w = init_coefficients(weight_expansion_, 1, 1.0 / (3.0 * fan_in), rng);
  for (size_t k = 0; k < w.size(); ++k) {
    weight_coefficients_.push_back(
        register_parameter("weight_" + weight_expansion_.blocks()[k].name, w[k]));
  }
  if (bias) {
    // The bias is a map from one trivial field to the output: its basis is the invariant
    // subspace of each output representation.
    auto expansion = std::make_unique<BasisExpansion>(one_trivial(in_type.group()), out_type, 1,
                                                      linear_pair_basis);
    if (!expansion->blocks().empty()) {
      // U(-1/sqrt(fan_in), 1/sqrt(fan_in)) has variance 1 / (3 fan_in), as the weight.
      std::vector<Tensor> b = init_coefficients(*expansion, 1, 1.0 / (3.0 * fan_in), rng);
      for (size_t k = 0; k < b.size(); ++k) {
        bias_coefficients_.push_back(
            register_parameter("bias_" + expansion->blocks()[k].name, b[k]));
      }
      bias_expansion_ = std::move(expansion);
    }
  }
}

Tensor EquiLinear::weight() const {
  return weight_cache_.get(weight_coefficients_, [this] {
    return reshape(weight_expansion_.expand(weight_coefficients_),
                   {out_type().size(), in_type().size()});
  });
}

Tensor EquiLinear::bias() const {
  if (!bias_expansion_) return Tensor();
  return bias_cache_.get(bias_coefficients_, [this] {
    return reshape(bias_expansion_->expand(bias_coefficients_), {out_type().size()});
  });
}

Tensor EquiLinear::forward_tensor(const Tensor& x) const {
  if (x.dim() < 1 || x.size(-1) != in_type().size()) {
    throw UserError("EquiLinear: input " + shape_string(x.shape()) + " needs " +
                    std::to_string(in_type().size()) + " channels last (" + in_type().name() + ")");
  }
  return linear(x, weight(), bias());
}

GeometricTensor EquiLinear::forward(const GeometricTensor& x) const {
  check_input(x);
  if (x.channel_axis() != x.tensor().dim() - 1) {
    throw UserError("EquiLinear: expects the channel axis last, got axis " +
                    std::to_string(x.channel_axis()) + " of " + shape_string(x.shape()));
  }
  return GeometricTensor(forward_tensor(x.tensor()), out_type(), -1);
}

}  // namespace efflow::equi
