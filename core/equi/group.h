// core/equi: exact equivariance to the cyclic rotation group C_N (the symmetry of planar
// manipulation scenes about the vertical axis). Depends on core/tensor and core/nn only.
//
// This header: the group C_N itself and its real representations. An element g in {0..N-1}
// stands for the rotation by 2*pi*g/N. The real irreducible representations are
//   rho_0        trivial, 1-D
//   rho_k        2-D rotation by k*theta, 1 <= k < N/2
//   rho_{N/2}    1-D sign (-1)^g, even N only
// and the regular representation is the N-D permutation e_h -> e_{g h}. N = 1 means "no
// symmetry": the only element is the identity and every representation is trivial.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "efflow_export.h"

namespace efflow::equi {

class EFFLOW_EXPORT CyclicGroup {
 public:
  // Throws UserError unless order >= 1.
  explicit CyclicGroup(int order);
  int order() const { return order_; }
  int identity() const { return 0; }
  int generator() const { return order_ > 1 ? 1 : 0; }
  int compose(int a, int b) const;  // the rotation a after b
  int inverse(int g) const;
  double angle_rad(int g) const;  // 2*pi*g/N, in [0, 2*pi)
  // All elements 0..N-1 in order.
  std::vector<int> elements() const;
  // True when g is a multiple of a quarter turn, i.e. maps the square pixel grid onto itself.
  bool is_quarter_turn(int g) const { return (4 * static_cast<int64_t>(g)) % order_ == 0; }
  std::string name() const;  // "C8"
  bool operator==(const CyclicGroup& other) const { return order_ == other.order_; }

 private:
  int order_;
};

// One representation of C_N: an irrep (frequency k) or the regular representation.
class EFFLOW_EXPORT Representation {
 public:
  enum class Kind : uint8_t { kIrrep, kRegular };

  static Representation trivial(const CyclicGroup& group) { return irrep(group, 0); }
  // Throws UserError unless 0 <= k <= N/2.
  static Representation irrep(const CyclicGroup& group, int k);
  static Representation regular(const CyclicGroup& group);

  const CyclicGroup& group() const { return group_; }
  Kind kind() const { return kind_; }
  int frequency() const { return frequency_; }  // irreps only; 0 for the regular rep
  int size() const;
  bool is_trivial() const { return kind_ == Kind::kIrrep && frequency_ == 0; }
  bool is_regular() const { return kind_ == Kind::kRegular; }
  // "trivial", "irrep1", "sign" (k = N/2), "regular".
  std::string name() const;

  // rho(g), size() x size(), in double. Regular: column h has its one at row g*h.
  Eigen::MatrixXd matrix(int g) const;
  // The value on a generator (which determines the whole representation of a cyclic group).
  Eigen::MatrixXd generator_matrix() const { return matrix(group_.generator()); }

  bool operator==(const Representation& other) const {
    return group_ == other.group_ && kind_ == other.kind_ && frequency_ == other.frequency_;
  }
  bool operator!=(const Representation& other) const { return !(*this == other); }

 private:
  Representation(const CyclicGroup& group, Kind kind, int frequency)
      : group_(group), kind_(kind), frequency_(frequency) {}
  CyclicGroup group_;
  Kind kind_;
  int frequency_;
};

}  // namespace efflow::equi
