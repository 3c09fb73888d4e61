#include "efflow/equi/image_rotation.h"

#include <cmath>

#include "efflow/tensor/ops.h"

namespace efflow::equi {

namespace {

template <class T>
void rotate_planes(const T* in, T* out, int64_t planes, int64_t h, int64_t w, double c, double s,
                   bool exact) {
  const double cx = 0.5 * static_cast<double>(w - 1), cy = 0.5 * static_cast<double>(h - 1);
  for (int64_t i = 0; i < h; ++i) {
    for (int64_t j = 0; j < w; ++j) {
      const double x = static_cast<double>(j) - cx, y = cy - static_cast<double>(i);
      // Source point R^{-1} (x, y), back in pixel coordinates.
      const double sx = c * x + s * y, sy = -s * x + c * y;
      const double col = sx + cx, row = cy - sy;
      if (exact) {
        const int64_t r = std::llround(row), q = std::llround(col);
        for (int64_t p = 0; p < planes; ++p) {
          out[(p * h + i) * w + j] =
              (r >= 0 && r < h && q >= 0 && q < w) ? in[(p * h + r) * w + q] : T(0);
        }
        continue;
      }
      const double r0 = std::floor(row), q0 = std::floor(col);
      const double fr = row - r0, fq = col - q0;
      const int64_t ri = static_cast<int64_t>(r0), qi = static_cast<int64_t>(q0);
      const int64_t rs[2] = {ri, ri + 1}, qs[2] = {qi, qi + 1};
      const double wr[2] = {1.0 - fr, fr}, wq[2] = {1.0 - fq, fq};
      for (int64_t p = 0; p < planes; ++p) {
        double acc = 0.0;
        for (int a = 0; a < 2; ++a) {
          if (rs[a] < 0 || rs[a] >= h) continue;
          for (int b = 0; b < 2; ++b) {
            if (qs[b] < 0 || qs[b] >= w) continue;
            acc += wr[a] * wq[b] * static_cast<double>(in[(p * h + rs[a]) * w + qs[b]]);
          }
        }
        out[(p * h + i) * w + j] = static_cast<T>(acc);
      }
    }
  }
}

}  // namespace

Tensor rotate_image_plane(const Tensor& x, const CyclicGroup& group, int g) {
  if (x.dim() < 2)
    throw UserError("rotate_image_plane: needs [..., H, W], got " + shape_string(x.shape()));
  const int64_t h = x.size(-2), w = x.size(-1);
  const bool exact = group.is_quarter_turn(g);
  if (exact && (g % group.order()) != 0 && h != w) {
    throw UserError("rotate_image_plane: a quarter turn needs a square image, got " +
                    shape_string(x.shape()));
  }
  double c, s;
  if (exact) {
    static constexpr double kCos[4] = {1, 0, -1, 0}, kSin[4] = {0, 1, 0, -1};
    const int quarter = static_cast<int>((4 * static_cast<int64_t>(g)) / group.order());
    c = kCos[quarter];
    s = kSin[quarter];
  } else {
    c = std::cos(group.angle_rad(g));
    s = std::sin(group.angle_rad(g));
  }
  Tensor src = x.detach();
  Tensor out = Tensor::empty(x.shape(), x.dtype());
  const int64_t planes = x.numel() / (h * w);
  if (x.dtype() == DType::kFloat64) {
    rotate_planes(src.data<double>(), out.data<double>(), planes, h, w, c, s, exact);
  } else {
    rotate_planes(src.data<float>(), out.data<float>(), planes, h, w, c, s, exact);
  }
  return out;
}

GeometricTensor rotate_image(const GeometricTensor& x, int g) {
  if (x.tensor().dim() != 4 || x.channel_axis() != 1) {
    throw UserError("rotate_image: needs a typed image [B, C, H, W] with channel axis 1, got " +
                    shape_string(x.shape()) + " with channel axis " +
                    std::to_string(x.channel_axis()));
  }
  Tensor spatial = rotate_image_plane(x.tensor(), x.type().group(), g);
  return GeometricTensor(act_on_channels(spatial, x.type(), g, 1), x.type(), 1);
}

Tensor circular_mask(int64_t height, int64_t width, double radius, DType dtype) {
  std::vector<double> values(static_cast<size_t>(height * width));
  const double cx = 0.5 * static_cast<double>(width - 1),
               cy = 0.5 * static_cast<double>(height - 1);
  for (int64_t i = 0; i < height; ++i) {
    for (int64_t j = 0; j < width; ++j) {
      const double dx = static_cast<double>(j) - cx, dy = static_cast<double>(i) - cy;
      values[i * width + j] = dx * dx + dy * dy <= radius * radius ? 1.0 : 0.0;
    }
  }
  Tensor m = Tensor::from_vector({height, width}, std::span<const double>(values));
  return dtype == DType::kFloat64 ? m : m.to(dtype);
}

}  // namespace efflow::equi
