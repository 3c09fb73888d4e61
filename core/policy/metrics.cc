#include "efflow/policy/metrics.h"

#include <algorithm>
#include <cmath>

namespace efflow {
namespace {

// Projections of each row of a [rows, d] matrix onto direction w, sorted.
std::vector<double> sorted_projection(const std::vector<double>& x, int64_t rows, int64_t d,
                                      const std::vector<double>& w) {
  std::vector<double> p(rows);
  for (int64_t r = 0; r < rows; ++r) {
    double s = 0;
    for (int64_t j = 0; j < d; ++j) s += x[r * d + j] * w[j];
    p[r] = s;
  }
  std::sort(p.begin(), p.end());
  return p;
}

// Quantile q in [0, 1] of sorted values, linear interpolation.
double quantile(const std::vector<double>& sorted, double q) {
  const double pos = q * (static_cast<double>(sorted.size()) - 1);
  const size_t i = static_cast<size_t>(pos);
  if (i + 1 >= sorted.size()) return sorted.back();
  const double f = pos - static_cast<double>(i);
  return sorted[i] * (1 - f) + sorted[i + 1] * f;
}

}  // namespace

double sliced_wasserstein(const Tensor& a, const Tensor& b, int projections, Rng& rng) {
  const int64_t na = a.size(0), nb = b.size(0);
  const int64_t d = a.numel() / na;
  EFFLOW_CHECK(b.numel() / nb == d)
      << "sliced_wasserstein: sample sizes differ: " << shape_string(a.shape()) << " vs "
      << shape_string(b.shape());
  EFFLOW_CHECK(projections > 0 && na > 1 && nb > 1) << "sliced_wasserstein: too few samples";
  const std::vector<double> xa = a.to_vector(), xb = b.to_vector();
  const int64_t grid = std::max(na, nb);
  double total = 0;
  for (int p = 0; p < projections; ++p) {
    std::vector<double> w(d);
    double norm = 0;
    for (double& v : w) {
      v = rng.normal();
      norm += v * v;
    }
    norm = std::sqrt(norm);
    for (double& v : w) v /= norm;
    const std::vector<double> pa = sorted_projection(xa, na, d, w);
    const std::vector<double> pb = sorted_projection(xb, nb, d, w);
    double sq = 0;
    for (int64_t i = 0; i < grid; ++i) {
      const double q = (static_cast<double>(i) + 0.5) / grid;
      const double diff = quantile(pa, q) - quantile(pb, q);
      sq += diff * diff;
    }
    total += sq / grid;
  }
  return std::sqrt(total / projections);
}

double mean_velocity_change(const SampleTrace& trace) {
  EFFLOW_CHECK(trace.outputs.size() >= 2) << "mean_velocity_change: needs >= 2 evaluations";
  double total = 0;
  int64_t count = 0;
  for (size_t i = 0; i + 1 < trace.outputs.size(); ++i) {
    const std::vector<double> u0 = trace.outputs[i].to_vector();
    const std::vector<double> u1 = trace.outputs[i + 1].to_vector();
    const int64_t rows = trace.outputs[i].size(0);
    const int64_t d = static_cast<int64_t>(u0.size()) / rows;
    for (int64_t r = 0; r < rows; ++r) {
      double sq = 0;
      for (int64_t j = 0; j < d; ++j) {
        const double diff = u1[r * d + j] - u0[r * d + j];
        sq += diff * diff;
      }
      total += std::sqrt(sq);
      ++count;
    }
  }
  return total / static_cast<double>(count);
}

}  // namespace efflow
