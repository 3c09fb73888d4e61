#include "efflow/policy/geometry.h"

#include <sstream>

#include "efflow/base/error.h"

namespace efflow {

void PlanarLayout::check_valid() const {
  std::vector<int> seen(dim(), 0);
  auto mark = [&](int64_t i) {
    EFFLOW_CHECK(i >= 0 && i < dim()) << "PlanarLayout: index " << i << " outside 0.." << dim() - 1;
    ++seen[i];
  };
  for (auto [x, y] : vectors) {
    mark(x);
    mark(y);
  }
  for (int64_t s : scalars) mark(s);
  for (int64_t i = 0; i < dim(); ++i) {
    EFFLOW_CHECK(seen[i] == 1) << "PlanarLayout: index " << i << " used " << seen[i] << " times";
  }
}

std::string PlanarLayout::to_string() const {
  std::ostringstream out;
  out << vectors.size() << " planar vectors {";
  for (size_t i = 0; i < vectors.size(); ++i)
    out << (i ? ", " : "") << "(" << vectors[i].first << "," << vectors[i].second << ")";
  out << "} + " << scalars.size() << " scalars {";
  for (size_t i = 0; i < scalars.size(); ++i) out << (i ? ", " : "") << scalars[i];
  out << "}";
  return out.str();
}

PlanarLayout PlanarLayout::pose10() {
  // [x, y, z, R00, R01, R02, R10, R11, R12, gripper]: rows of R are (R00 R01 R02), (R10 R11 R12);
  // a rotation about z acts on the left of R, mixing the two rows column by column.
  return PlanarLayout{{{0, 1}, {3, 6}, {4, 7}, {5, 8}}, {2, 9}};
}

PlanarLayout PlanarLayout::planar2() { return PlanarLayout{{{0, 1}}, {}}; }

PlanarLayout PlanarLayout::planar_sequence(int64_t count) {
  PlanarLayout layout;
  for (int64_t i = 0; i < count; ++i) layout.vectors.push_back({2 * i, 2 * i + 1});
  return layout;
}

PlanarLayout PlanarLayout::concat(const PlanarLayout& other) const {
  PlanarLayout out = *this;
  const int64_t shift = dim();
  for (auto [x, y] : other.vectors) out.vectors.push_back({x + shift, y + shift});
  for (int64_t s : other.scalars) out.scalars.push_back(s + shift);
  return out;
}

}  // namespace efflow
