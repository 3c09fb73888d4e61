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
  const size_t n = trace.states.size();
  EFFLOW_CHECK(n >= 3 && trace.times.size() == n)
      << "mean_velocity_change: needs >= 3 recorded states with their times (got " << n
      << " states, " << trace.times.size() << " times)";
  // v_i = (x_{i+1} - x_i) / (t_{i+1} - t_i): the displacement the sampler actually made per unit
  // of path time, whatever the network outputs (velocity, epsilon, average velocity).
  std::vector<std::vector<double>> velocity;
  for (size_t i = 0; i + 1 < n; ++i) {
    const double dt = trace.times[i + 1] - trace.times[i];
    EFFLOW_CHECK(dt > 0) << "mean_velocity_change: path times must increase (step " << i << ")";
    const std::vector<double> x0 = trace.states[i].to_vector();
    const std::vector<double> x1 = trace.states[i + 1].to_vector();
    EFFLOW_CHECK(x0.size() == x1.size()) << "mean_velocity_change: state sizes differ";
    std::vector<double> v(x0.size());
    for (size_t j = 0; j < v.size(); ++j) v[j] = (x1[j] - x0[j]) / dt;
    velocity.push_back(std::move(v));
  }
  const int64_t rows = trace.states[0].size(0);
  const int64_t d = static_cast<int64_t>(velocity[0].size()) / rows;
  double total = 0;
  int64_t count = 0;
  for (size_t i = 0; i + 1 < velocity.size(); ++i) {
    for (int64_t r = 0; r < rows; ++r) {
      double sq = 0;
      for (int64_t j = 0; j < d; ++j) {
        const double diff = velocity[i + 1][r * d + j] - velocity[i][r * d + j];
        sq += diff * diff;
      }
      total += std::sqrt(sq);
      ++count;
    }
  }
  return total / static_cast<double>(count);
}

}  // namespace efflow
