#include "efflow/equi/group.h"

#include <cmath>
#include <numbers>

#include "efflow/base/error.h"

namespace efflow::equi {

CyclicGroup::CyclicGroup(int order) : order_(order) {
  if (order < 1) {
    throw UserError("cyclic group order must be >= 1 (1 = no symmetry), got " +
                    std::to_string(order));
  }
}

int CyclicGroup::compose(int a, int b) const {
  EFFLOW_CHECK(a >= 0 && a < order_ && b >= 0 && b < order_) << "elements of " << name();
  return (a + b) % order_;
}

int CyclicGroup::inverse(int g) const {
  EFFLOW_CHECK(g >= 0 && g < order_) << "element " << g << " of " << name();
  return (order_ - g) % order_;
}

double CyclicGroup::angle_rad(int g) const {
  EFFLOW_CHECK(g >= 0 && g < order_) << "element " << g << " of " << name();
  return 2.0 * std::numbers::pi * g / order_;
}

std::string CyclicGroup::name() const {
  std::string out = "C";
  out += std::to_string(order_);
  return out;
}

std::vector<int> CyclicGroup::elements() const {
  std::vector<int> out(order_);
  for (int g = 0; g < order_; ++g) out[g] = g;
  return out;
}

Representation Representation::irrep(const CyclicGroup& group, int k) {
  if (k < 0 || 2 * k > group.order()) {
    throw UserError("irrep frequency of " + group.name() + " must be in [0, " +
                    std::to_string(group.order() / 2) + "], got " + std::to_string(k));
  }
  return Representation(group, Kind::kIrrep, k);
}

Representation Representation::regular(const CyclicGroup& group) {
  return Representation(group, Kind::kRegular, 0);
}

int Representation::size() const {
  if (kind_ == Kind::kRegular) return group_.order();
  if (frequency_ == 0 || 2 * frequency_ == group_.order()) return 1;
  return 2;
}

std::string Representation::name() const {
  if (kind_ == Kind::kRegular) return "regular";
  if (frequency_ == 0) return "trivial";
  if (2 * frequency_ == group_.order()) return "sign";
  std::string out = "irrep";
  out += std::to_string(frequency_);
  return out;
}

Eigen::MatrixXd Representation::matrix(int g) const {
  const int n = group_.order();
  EFFLOW_CHECK(g >= 0 && g < n) << "element " << g << " of " << group_.name();
  if (kind_ == Kind::kRegular) {
    Eigen::MatrixXd m = Eigen::MatrixXd::Zero(n, n);
    for (int h = 0; h < n; ++h) m((g + h) % n, h) = 1.0;
    return m;
  }
  if (frequency_ == 0) return Eigen::MatrixXd::Ones(1, 1);
  // Exact values where they exist, so that quarter turns and the sign irrep are permutations
  // with signs rather than approximations (cos(pi/2) is not 0 in floating point).
  const int64_t step = (static_cast<int64_t>(frequency_) * g) % n;  // angle = 2*pi*step/n
  double c, s;
  if ((4 * step) % n == 0) {
    static constexpr double kCos[4] = {1, 0, -1, 0}, kSin[4] = {0, 1, 0, -1};
    const int quarter = static_cast<int>(4 * step / n);
    c = kCos[quarter];
    s = kSin[quarter];
  } else {
    const double angle = 2.0 * std::numbers::pi * static_cast<double>(step) / n;
    c = std::cos(angle);
    s = std::sin(angle);
  }
  if (2 * frequency_ == n) return Eigen::MatrixXd::Constant(1, 1, c);
  Eigen::MatrixXd m(2, 2);
  m << c, -s, s, c;
  return m;
}

}  // namespace efflow::equi
