#include "efflow/equi/conv2d.h"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <map>
#include <tuple>

#include "efflow/equi/equi_linear.h"

namespace efflow::equi {

namespace {

// The smooth spatial functions sampled at point (x, y) after rotating it by -angle, i.e.
// phi_m(R^{-1} p), for every m; masked outside the disk.
std::vector<double> spatial_functions(double x, double y, double angle, int64_t kernel_size,
                                      double sigma, int max_frequency) {
  const int64_t radius = kernel_size / 2;
  const double rho = std::hypot(x, y);
  const double phi = std::atan2(y, x) - angle;
  const bool inside = rho <= static_cast<double>(radius) + 0.5;
  std::vector<double> out;
  for (int64_t r = 0; r <= radius; ++r) {
    const double ring = inside ? std::exp(-0.5 * (rho - r) * (rho - r) / (sigma * sigma)) : 0.0;
    out.push_back(ring);
    // Angular frequencies up to 2r: what a ring of ~8r grid points can carry without aliasing.
    for (int64_t j = 1; j <= std::min<int64_t>(2 * r, max_frequency); ++j) {
      // At the centre the angle is undefined; rings with r > 0 vanish there anyway only
      // approximately, so zero the harmonics explicitly.
      const bool at_centre = rho < 1e-12;
      out.push_back(at_centre ? 0.0 : ring * std::cos(static_cast<double>(j) * phi));
      out.push_back(at_centre ? 0.0 : ring * std::sin(static_cast<double>(j) * phi));
    }
  }
  return out;
}

Eigen::MatrixXd build_filter_basis(const Representation& in, const Representation& out, int64_t k,
                                   double sigma, int max_frequency) {
  const CyclicGroup& group = in.group();
  const int n = group.order();
  const int da = in.size(), db = out.size();
  const int64_t s = k * k;
  const int64_t radius = k / 2;
  const int64_t num_functions =
      static_cast<int64_t>(spatial_functions(0, 0, 0, k, sigma, max_frequency).size());
  // Rows: the spanning set (function m, matrix unit E_ij); columns: (out comp, in comp, pos).
  const int64_t rows = num_functions * db * da, cols = db * da * s;
  Eigen::MatrixXd span = Eigen::MatrixXd::Zero(rows, cols);
  std::vector<Eigen::MatrixXd> rho_in(n), rho_out(n);
  for (int g = 0; g < n; ++g) {
    rho_in[g] = in.matrix(g);
    rho_out[g] = out.matrix(g);
  }
  for (int64_t u = 0; u < k; ++u) {
    for (int64_t v = 0; v < k; ++v) {
      const double x = static_cast<double>(v - radius), y = static_cast<double>(radius - u);
      const int64_t pos = u * k + v;
      for (int g = 0; g < n; ++g) {
        const std::vector<double> f =
            spatial_functions(x, y, group.angle_rad(g), k, sigma, max_frequency);
        // W(p) += (1/N) f_m(R_g^{-1} p) rho_b(g) E_ij rho_a(g)^T
        for (int64_t m = 0; m < num_functions; ++m) {
          if (f[m] == 0.0) continue;
          for (int i = 0; i < db; ++i) {
            for (int j = 0; j < da; ++j) {
              const int64_t row = (m * db + i) * da + j;
              for (int o = 0; o < db; ++o) {
                const double left = rho_out[g](o, i);
                if (left == 0.0) continue;
                for (int c = 0; c < da; ++c) {
                  span(row, (o * da + c) * s + pos) += f[m] * left * rho_in[g](c, j) / n;
                }
              }
            }
          }
        }
      }
    }
  }
  // Orthonormal basis of the row space through the smaller Gram matrix.
  Eigen::MatrixXd basis;
  if (rows <= cols) {
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(span * span.transpose());
    const Eigen::VectorXd& lambda = eig.eigenvalues();
    const double tol = 1e-10 * std::max(lambda.maxCoeff(), 1e-300);
    std::vector<Eigen::VectorXd> kept;
    for (int64_t i = lambda.size() - 1; i >= 0; --i) {
      if (lambda(i) > tol)
        kept.push_back(span.transpose() * eig.eigenvectors().col(i) / std::sqrt(lambda(i)));
    }
    basis.resize(static_cast<int64_t>(kept.size()), cols);
    for (size_t i = 0; i < kept.size(); ++i) basis.row(static_cast<int64_t>(i)) = kept[i];
  } else {
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(span.transpose() * span);
    const Eigen::VectorXd& lambda = eig.eigenvalues();
    const double tol = 1e-10 * std::max(lambda.maxCoeff(), 1e-300);
    std::vector<int64_t> kept;
    for (int64_t i = lambda.size() - 1; i >= 0; --i) {
      if (lambda(i) > tol) kept.push_back(i);
    }
    basis.resize(static_cast<int64_t>(kept.size()), cols);
    for (size_t i = 0; i < kept.size(); ++i) {
      basis.row(static_cast<int64_t>(i)) = eig.eigenvectors().col(kept[i]).transpose();
    }
  }
  return basis;
}

}  // namespace

const Eigen::MatrixXd& steerable_filter_basis(const Representation& in, const Representation& out,
                                              int64_t kernel_size, double ring_sigma,
                                              int max_frequency) {
  using Key = std::tuple<int, int, int, int, int, int64_t, double, int>;
  static std::mutex mutex;
  static std::map<Key, Eigen::MatrixXd> cache;
  const Key key{in.group().order(), static_cast<int>(in.kind()),
                in.frequency(),     static_cast<int>(out.kind()),
                out.frequency(),    kernel_size,
                ring_sigma,         max_frequency};
  std::lock_guard<std::mutex> lock(mutex);
  auto it = cache.find(key);
  if (it == cache.end()) {
    it = cache.emplace(key, build_filter_basis(in, out, kernel_size, ring_sigma, max_frequency))
             .first;
  }
  return it->second;
}

namespace {
const EquiConv2dOptions& validated(const EquiConv2dOptions& o) {
  if (o.kernel_size < 1 || o.kernel_size % 2 == 0) {
    throw UserError("EquiConv2d: kernel_size must be odd and positive, got " +
                    std::to_string(o.kernel_size));
  }
  if (o.stride < 1) throw UserError("EquiConv2d: stride must be >= 1");
  if (o.padding < -1) throw UserError("EquiConv2d: padding must be >= 0 (or -1 for K/2)");
  if (!(o.ring_sigma > 0)) throw UserError("EquiConv2d: ring_sigma must be > 0");
  if (o.max_frequency < 0) throw UserError("EquiConv2d: max_frequency must be >= 0");
  return o;
}
}  // namespace

EquiConv2d::EquiConv2d(const FieldType& in_type, const FieldType& out_type,
                       const EquiConv2dOptions& options, Rng& rng)
    : EquiModule(in_type, out_type),
      options_(validated(options)),
      weight_expansion_(
          in_type, out_type, options.kernel_size * options.kernel_size,
          [k = options.kernel_size, sigma = options.ring_sigma, f = options.max_frequency](
              const Representation& a, const Representation& b) {
            return steerable_filter_basis(a, b, k, sigma, f);
          }) {
  if (options_.padding < 0) options_.padding = options_.kernel_size / 2;
  const int64_t s = options_.kernel_size * options_.kernel_size;
  const double fan_in = static_cast<double>(std::max<int64_t>(in_type.size() * s, 1));
  std::vector<Tensor> w = init_coefficients(weight_expansion_, s, 1.0 / (3.0 * fan_in), rng);
  for (size_t k = 0; k < w.size(); ++k) {
    weight_coefficients_.push_back(
        register_parameter("weight_" + weight_expansion_.blocks()[k].name, w[k]));
  }
  if (options_.bias) {
    auto expansion = std::make_unique<BasisExpansion>(FieldType::trivial(in_type.group(), 1),
                                                      out_type, 1, linear_pair_basis);
    if (!expansion->blocks().empty()) {
      std::vector<Tensor> b = init_coefficients(*expansion, 1, 1.0 / (3.0 * fan_in), rng);
      for (size_t k = 0; k < b.size(); ++k) {
        bias_coefficients_.push_back(
            register_parameter("bias_" + expansion->blocks()[k].name, b[k]));
      }
      bias_expansion_ = std::move(expansion);
    }
  }
}

Tensor EquiConv2d::weight() const {
  return weight_cache_.get(weight_coefficients_, [this] {
    const int64_t k = options_.kernel_size;
    return reshape(weight_expansion_.expand(weight_coefficients_),
                   {out_type().size(), in_type().size(), k, k});
  });
}

Tensor EquiConv2d::bias() const {
  if (!bias_expansion_) return Tensor();
  return bias_cache_.get(bias_coefficients_, [this] {
    return reshape(bias_expansion_->expand(bias_coefficients_), {out_type().size()});
  });
}

GeometricTensor EquiConv2d::forward(const GeometricTensor& x) const {
  check_input(x);
  if (x.tensor().dim() != 4 || x.channel_axis() != 1) {
    throw UserError("EquiConv2d: needs [B, C, H, W] with channel axis 1, got " +
                    shape_string(x.shape()) + " with channel axis " +
                    std::to_string(x.channel_axis()));
  }
  Conv2dOptions conv;
  conv.stride = {options_.stride, options_.stride};
  conv.padding = {options_.padding, options_.padding};
  return GeometricTensor(conv2d(x.tensor(), weight(), bias(), conv), out_type(), 1);
}

}  // namespace efflow::equi
