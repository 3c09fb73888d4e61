#include "efflow/equi/intertwiner.h"

#include <Eigen/SVD>
#include <cmath>
#include <cstring>
#include <map>
#include <tuple>

#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"

namespace efflow::equi {

Eigen::MatrixXd solve_intertwiner_space(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  EFFLOW_CHECK(a.rows() == a.cols() && b.rows() == b.cols()) << "square representation matrices";
  const int64_t rows = b.rows(), cols = a.rows(), n = rows * cols;
  // vec(W a - b W) = M vec(W), vec row-major: index (i, j) -> i * cols + j.
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(n, n);
  for (int64_t i = 0; i < rows; ++i) {
    for (int64_t j = 0; j < cols; ++j) {
      for (int64_t k = 0; k < cols; ++k) m(i * cols + j, i * cols + k) += a(k, j);
      for (int64_t k = 0; k < rows; ++k) m(i * cols + j, k * cols + j) -= b(i, k);
    }
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(m, Eigen::ComputeFullV);
  const Eigen::VectorXd& sigma = svd.singularValues();
  const double tol = 1e-9 * std::max(1.0, sigma.size() > 0 ? sigma(0) : 0.0);
  int64_t rank = 0;
  while (rank < sigma.size() && sigma(rank) > tol) ++rank;
  // Right singular vectors beyond the rank span the null space; they are orthonormal.
  return svd.matrixV().rightCols(n - rank).transpose();
}

const Eigen::MatrixXd& intertwiner_basis(const Representation& in, const Representation& out) {
  EFFLOW_CHECK(in.group() == out.group()) << "representations of one group";
  using Key = std::tuple<int, int, int, int, int>;
  static std::mutex mutex;
  static std::map<Key, Eigen::MatrixXd> cache;
  const Key key{in.group().order(), static_cast<int>(in.kind()), in.frequency(),
                static_cast<int>(out.kind()), out.frequency()};
  std::lock_guard<std::mutex> lock(mutex);
  auto it = cache.find(key);
  if (it == cache.end()) {
    it = cache.emplace(key, solve_intertwiner_space(in.generator_matrix(), out.generator_matrix()))
             .first;
  }
  return it->second;  // std::map never moves its nodes, so the reference stays valid
}

std::vector<Eigen::MatrixXd> intertwiner_basis(const FieldType& in, const FieldType& out) {
  std::vector<Eigen::MatrixXd> basis;
  for (int64_t o = 0; o < out.num_fields(); ++o) {
    const Representation& ro = out.representations()[o];
    for (int64_t i = 0; i < in.num_fields(); ++i) {
      const Representation& ri = in.representations()[i];
      const Eigen::MatrixXd& pair = intertwiner_basis(ri, ro);
      for (int64_t d = 0; d < pair.rows(); ++d) {
        Eigen::MatrixXd w = Eigen::MatrixXd::Zero(out.size(), in.size());
        for (int r = 0; r < ro.size(); ++r) {
          for (int c = 0; c < ri.size(); ++c) {
            w(out.field_offset(o) + r, in.field_offset(i) + c) = pair(d, r * ri.size() + c);
          }
        }
        basis.push_back(std::move(w));
      }
    }
  }
  return basis;
}

namespace {

// Groups the fields of `type` by distinct representation (in order of first appearance) and
// returns, for each channel, its position when fields are sorted by that grouping.
void sort_by_representation(const FieldType& type, std::vector<Representation>& reps,
                            std::vector<int64_t>& counts, std::vector<int64_t>& order,
                            bool& sorted) {
  std::vector<int> rep_of_field;
  for (const Representation& rep : type.representations()) {
    size_t r = 0;
    while (r < reps.size() && reps[r] != rep) ++r;
    if (r == reps.size()) {
      reps.push_back(rep);
      counts.push_back(0);
    }
    rep_of_field.push_back(static_cast<int>(r));
    ++counts[r];
  }
  // Sorted layout: all fields of reps[0], then reps[1], ...; channel offsets of each group.
  std::vector<int64_t> group_offset(reps.size(), 0), next(reps.size(), 0);
  for (size_t r = 1; r < reps.size(); ++r) {
    group_offset[r] = group_offset[r - 1] + counts[r - 1] * reps[r - 1].size();
  }
  order.assign(static_cast<size_t>(type.size()), 0);
  sorted = true;
  for (int64_t f = 0; f < type.num_fields(); ++f) {
    const int r = rep_of_field[f];
    const int d = reps[r].size();
    for (int c = 0; c < d; ++c) {
      const int64_t channel = type.field_offset(f) + c;
      order[channel] = group_offset[r] + next[r] * d + c;
      if (order[channel] != channel) sorted = false;
    }
    ++next[r];
  }
}

const void* raw_data(const Tensor& t) {
  if (t.dtype() == DType::kFloat64) return t.data<double>();
  return t.data<float>();
}

}  // namespace

BasisExpansion::BasisExpansion(const FieldType& in, const FieldType& out, int64_t spatial_size,
                               const PairBasis& pair_basis)
    : in_(in), out_(out), spatial_size_(spatial_size) {
  if (!(in.group() == out.group())) {
    throw UserError("equivariant map between field types of different groups: " + in.name() +
                    " -> " + out.name());
  }
  EFFLOW_CHECK(spatial_size >= 1) << "spatial size " << spatial_size;
  sort_by_representation(in_, in_reps_, in_count_, in_order_, in_sorted_);
  sort_by_representation(out_, out_reps_, out_count_, out_order_, out_sorted_);
  for (size_t o = 0; o < out_reps_.size(); ++o) {
    for (size_t i = 0; i < in_reps_.size(); ++i) {
      Eigen::MatrixXd basis = pair_basis(in_reps_[i], out_reps_[o]);
      EFFLOW_CHECK(basis.rows() == 0 || basis.cols() == static_cast<int64_t>(in_reps_[i].size()) *
                                                            out_reps_[o].size() * spatial_size)
          << "pair basis " << in_reps_[i].name() << " -> " << out_reps_[o].name() << " has "
          << basis.cols() << " columns";
      if (basis.rows() == 0) continue;
      Block block;
      block.name = out_reps_[o].name() + "_from_" + in_reps_[i].name();
      block.out_fields = out_count_[o];
      block.in_fields = in_count_[i];
      block.basis_dim = basis.rows();
      block.out_rep = static_cast<int>(o);
      block.in_rep = static_cast<int>(i);
      block.out_rep_size = out_reps_[o].size();
      block.in_rep_size = in_reps_[i].size();
      blocks_.push_back(block);
      basis_.push_back(std::move(basis));
    }
  }
  basis_f32_.resize(blocks_.size());
  basis_f64_.resize(blocks_.size());
}

int64_t BasisExpansion::total_coefficients() const {
  int64_t n = 0;
  for (const Block& b : blocks_) n += b.out_fields * b.in_fields * b.basis_dim;
  return n;
}

const Tensor& BasisExpansion::basis_tensor(size_t block, DType dtype) const {
  std::lock_guard<std::mutex> lock(tensor_mutex_);
  std::vector<Tensor>& slot = dtype == DType::kFloat64 ? basis_f64_ : basis_f32_;
  if (!slot[block].defined()) {
    const Eigen::MatrixXd& b = basis_[block];
    std::vector<double> row_major(static_cast<size_t>(b.size()));
    for (int64_t r = 0; r < b.rows(); ++r) {
      for (int64_t c = 0; c < b.cols(); ++c) row_major[r * b.cols() + c] = b(r, c);
    }
    Tensor t = Tensor::from_vector({b.rows(), b.cols()}, std::span<const double>(row_major));
    slot[block] = dtype == DType::kFloat64 ? t : t.to(dtype);
  }
  return slot[block];
}

Tensor BasisExpansion::expand(const std::vector<Tensor>& coefficients) const {
  EFFLOW_CHECK(coefficients.size() == blocks_.size())
      << "expand: " << coefficients.size() << " coefficient tensors for " << blocks_.size()
      << " blocks";
  DType dtype = DType::kFloat32;
  if (!coefficients.empty()) dtype = coefficients[0].dtype();
  const int64_t s = spatial_size_;
  // Rows strips of the sorted layout, one per distinct output representation.
  std::vector<Tensor> strips;
  for (size_t o = 0; o < out_reps_.size(); ++o) {
    const int64_t nb = out_count_[o], db = out_reps_[o].size();
    std::vector<Tensor> parts;
    for (size_t i = 0; i < in_reps_.size(); ++i) {
      const int64_t na = in_count_[i], da = in_reps_[i].size();
      size_t k = 0;
      while (k < blocks_.size() && !(blocks_[k].out_rep == static_cast<int>(o) &&
                                     blocks_[k].in_rep == static_cast<int>(i)))
        ++k;
      if (k == blocks_.size()) {
        parts.push_back(Tensor::zeros({nb * db, na * da, s}, dtype));
        continue;
      }
      const Tensor& c = coefficients[k];
      EFFLOW_CHECK(c.shape() == blocks_[k].coefficient_shape())
          << "coefficients of block " << blocks_[k].name << ": " << shape_string(c.shape());
      Tensor w = matmul(reshape(c, {nb * na, blocks_[k].basis_dim}), basis_tensor(k, dtype));
      w = permute(reshape(w, {nb, na, db, da, s}), {0, 2, 1, 3, 4});
      parts.push_back(reshape(w, {nb * db, na * da, s}));
    }
    strips.push_back(parts.size() == 1 ? parts[0] : concat(parts, 1));
  }
  Tensor weight = strips.size() == 1 ? strips[0] : concat(strips, 0);
  if (!out_sorted_) weight = index_select(weight, 0, out_order_);
  if (!in_sorted_) weight = index_select(weight, 1, in_order_);
  return weight;
}

Tensor ExpandedWeightCache::get(const std::vector<Tensor>& parameters,
                                const std::function<Tensor()>& build) const {
  if (needs_grad(parameters)) return build();
  std::lock_guard<std::mutex> lock(mutex_);
  bool valid = cached_.defined() && snapshot_.size() == parameters.size();
  for (size_t i = 0; valid && i < parameters.size(); ++i) {
    const Tensor& p = parameters[i];
    const Tensor& q = snapshot_[i];
    valid = p.dtype() == q.dtype() && p.shape() == q.shape() &&
            std::memcmp(raw_data(p), raw_data(q),
                        static_cast<size_t>(p.numel()) * dtype_size(p.dtype())) == 0;
  }
  if (!valid) {
    NoGradGuard no_grad;
    cached_ = build();
    snapshot_.clear();
    for (const Tensor& p : parameters) snapshot_.push_back(p.detach().clone());
  }
  return cached_;
}

}  // namespace efflow::equi
