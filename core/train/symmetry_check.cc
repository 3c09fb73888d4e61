#include "efflow/train/symmetry_check.h"

#include <cmath>
#include <sstream>

#include "efflow/tensor/ops.h"
#include "efflow/train/experiment.h"

namespace efflow {

std::vector<FixedDirection> fixed_directions(const Tensor& rows, const PlanarLayout& layout,
                                             double threshold, double min_length) {
  EFFLOW_CHECK(rows.dim() == 2 && rows.size(1) == layout.dim())
      << "fixed_directions: rows " << shape_string(rows.shape()) << " for a layout of "
      << layout.dim() << " dims";
  const std::vector<double> v = rows.to_vector();
  const int64_t m = rows.size(0), d = rows.size(1);
  std::vector<FixedDirection> out;
  if (m == 0) return out;
  for (const auto& [x, y] : layout.vectors) {
    double sum_x = 0, sum_y = 0, sum_length = 0;
    for (int64_t r = 0; r < m; ++r) {
      const double vx = v[r * d + x], vy = v[r * d + y];
      sum_x += vx;
      sum_y += vy;
      sum_length += std::hypot(vx, vy);
    }
    if (sum_length < min_length * m) continue;
    const double resultant = std::hypot(sum_x, sum_y) / sum_length;
    if (resultant >= threshold) out.push_back({x, y, resultant});
  }
  return out;
}

namespace {

// [B, T, ...] -> [B * T, rest]: one row per step.
Tensor step_rows(const Tensor& x) {
  const int64_t steps = x.size(0) * x.size(1);
  return reshape(x, {steps, steps == 0 ? 0 : x.numel() / steps});
}

std::string two_digits(double x) {
  std::ostringstream s;
  s.precision(2);
  s << std::fixed << x;
  return s.str();
}

}  // namespace

std::vector<std::string> symmetry_warnings(const Experiment& e, const TrainingRows& demonstrated) {
  if (e.policy->network().encoder().condition_spec().group_order <= 1) return {};
  if (demonstrated.actions.numel() == 0) return {};
  const std::vector<FixedDirection> actions =
      fixed_directions(step_rows(demonstrated.actions), e.policy->shapes().action_layout);
  if (actions.empty()) return {};
  for (const ObservationFeature& f : e.data->observation_features()) {
    if (f.image || f.layout.vectors.empty()) continue;
    if (!fixed_directions(step_rows(demonstrated.observations.at(f.key)), f.layout).empty())
      return {};
  }
  std::string pairs, resultants;
  for (const FixedDirection& a : actions) {
    pairs += (pairs.empty() ? "(" : ", (") + std::to_string(a.x) + ", " + std::to_string(a.y) + ")";
    resultants += (resultants.empty() ? "" : ", ") + two_digits(a.resultant);
  }
  return {"action dims " + pairs + " point one way in every demonstration (mean resultant length " +
          resultants +
          ") and no observation does: an equivariant policy turns its actions with its "
          "observations, so it can only sample these at random around the circle. Observe what "
          "keeps that direction (for a TCP that never turns, its orientation: robot0_eef_quat)"};
}

}  // namespace efflow
