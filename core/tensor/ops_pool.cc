// 2-D pooling over the last two dimensions of [..., H, W] (every leading index is one plane):
// max, average (padding counted, as PyTorch's count_include_pad=True) and adaptive average.
// Planes run in parallel; the backward passes scatter into each plane's own gradient.
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "efflow/tensor/ops.h"
#include "efflow/tensor/tensor_impl.h"
#include "efflow/tensor/threads.h"

namespace efflow {
namespace {

constexpr int64_t kPoolGrain = 1 << 13;

struct PoolGeometry {
  int64_t planes = 0, in_h = 0, in_w = 0, out_h = 0, out_w = 0;
  int64_t in_plane() const { return in_h * in_w; }
  int64_t out_plane() const { return out_h * out_w; }
};

PoolGeometry pool_geometry(const Tensor& x, const char* op) {
  EFFLOW_CHECK(x.dim() >= 3) << op << ": expects [..., C, H, W], got " << shape_string(x.shape());
  PoolGeometry g;
  g.in_h = x.size(-2);
  g.in_w = x.size(-1);
  g.planes = g.in_plane() == 0 ? 0 : x.numel() / g.in_plane();
  return g;
}

int64_t pooled_size(int64_t in, int64_t kernel, int64_t stride, int64_t pad, const char* op) {
  EFFLOW_CHECK(kernel >= 1 && stride >= 1 && pad >= 0 && 2 * pad <= kernel)
      << op << ": kernel " << kernel << ", stride " << stride << ", padding " << pad
      << " (padding must be at most half the kernel)";
  const int64_t span = in + 2 * pad - kernel;
  EFFLOW_CHECK(span >= 0) << op << ": input size " << in << " is smaller than the kernel "
                          << kernel;
  return span / stride + 1;
}

Shape pooled_shape(const Tensor& x, int64_t out_h, int64_t out_w) {
  Shape shape = x.shape();
  shape[shape.size() - 2] = out_h;
  shape[shape.size() - 1] = out_w;
  return shape;
}

int64_t plane_grain(const PoolGeometry& g) {
  return std::max<int64_t>(1, kPoolGrain / std::max<int64_t>(1, g.in_plane()));
}

// Windows of average pooling: [start, end) clipped to the input, and the divisor.
struct AvgWindow {
  int64_t h0, h1, w0, w1;
  int64_t divisor;
};

AvgWindow avg_window(const Pool2dOptions& o, const PoolGeometry& g, int64_t oh, int64_t ow) {
  // PyTorch: the divisor is the window clipped to the padded input (count_include_pad).
  int64_t h0 = oh * o.stride[0] - o.padding[0], w0 = ow * o.stride[1] - o.padding[1];
  int64_t h1 = std::min(h0 + o.kernel[0], g.in_h + o.padding[0]);
  int64_t w1 = std::min(w0 + o.kernel[1], g.in_w + o.padding[1]);
  const int64_t divisor = (h1 - h0) * (w1 - w0);
  return {std::max<int64_t>(h0, 0), std::min(h1, g.in_h), std::max<int64_t>(w0, 0),
          std::min(w1, g.in_w), divisor};
}

}  // namespace

Tensor max_pool2d(const Tensor& x, const Pool2dOptions& o) {
  const char* op = "max_pool2d";
  PoolGeometry g = pool_geometry(x, op);
  g.out_h = pooled_size(g.in_h, o.kernel[0], o.stride[0], o.padding[0], op);
  g.out_w = pooled_size(g.in_w, o.kernel[1], o.stride[1], o.padding[1], op);
  Tensor out = Tensor::empty(pooled_shape(x, g.out_h, g.out_w), x.dtype());
  // Index of the maximum within its plane, for the backward pass.
  auto argmax = std::make_shared<std::vector<int32_t>>(out.numel());
  dispatch_dtype(x.dtype(), [&]<class T>() {
    const T* xp = x.data<T>();
    T* yp = out.data<T>();
    int32_t* am = argmax->data();
    parallel_for(g.planes, plane_grain(g), [&](int64_t p0, int64_t p1) {
      for (int64_t p = p0; p < p1; ++p) {
        const T* src = xp + p * g.in_plane();
        for (int64_t oh = 0; oh < g.out_h; ++oh) {
          const int64_t h0 = std::max<int64_t>(oh * o.stride[0] - o.padding[0], 0);
          const int64_t h1 = std::min(oh * o.stride[0] - o.padding[0] + o.kernel[0], g.in_h);
          for (int64_t ow = 0; ow < g.out_w; ++ow) {
            const int64_t w0 = std::max<int64_t>(ow * o.stride[1] - o.padding[1], 0);
            const int64_t w1 = std::min(ow * o.stride[1] - o.padding[1] + o.kernel[1], g.in_w);
            T best = -std::numeric_limits<T>::infinity();
            int64_t best_index = h0 * g.in_w + w0;
            for (int64_t ih = h0; ih < h1; ++ih) {
              for (int64_t iw = w0; iw < w1; ++iw) {
                const T v = src[ih * g.in_w + iw];
                if (v > best || std::isnan(v)) {
                  best = v;
                  best_index = ih * g.in_w + iw;
                  if (std::isnan(v)) break;
                }
              }
            }
            const int64_t k = p * g.out_plane() + oh * g.out_w + ow;
            yp[k] = best;
            am[k] = static_cast<int32_t>(best_index);
          }
        }
      }
    });
  });
  if (needs_grad(x)) {
    record(
        out, {x},
        [shape = x.shape(), g, argmax](const Tensor& gout) {
          Tensor gx = Tensor::zeros(shape, gout.dtype());
          dispatch_dtype(gout.dtype(), [&]<class T>() {
            const T* gp = gout.data<T>();
            T* dx = gx.data<T>();
            const int32_t* am = argmax->data();
            parallel_for(g.planes, plane_grain(g), [&](int64_t p0, int64_t p1) {
              for (int64_t p = p0; p < p1; ++p) {
                T* d = dx + p * g.in_plane();
                for (int64_t k = p * g.out_plane(); k < (p + 1) * g.out_plane(); ++k) {
                  d[am[k]] += gp[k];
                }
              }
            });
          });
          return Grads{gx};
        },
        op);
  }
  return out;
}

Tensor avg_pool2d(const Tensor& x, const Pool2dOptions& o) {
  const char* op = "avg_pool2d";
  PoolGeometry g = pool_geometry(x, op);
  g.out_h = pooled_size(g.in_h, o.kernel[0], o.stride[0], o.padding[0], op);
  g.out_w = pooled_size(g.in_w, o.kernel[1], o.stride[1], o.padding[1], op);
  Tensor out = Tensor::empty(pooled_shape(x, g.out_h, g.out_w), x.dtype());
  dispatch_dtype(x.dtype(), [&]<class T>() {
    const T* xp = x.data<T>();
    T* yp = out.data<T>();
    parallel_for(g.planes, plane_grain(g), [&](int64_t p0, int64_t p1) {
      for (int64_t p = p0; p < p1; ++p) {
        const T* src = xp + p * g.in_plane();
        for (int64_t oh = 0; oh < g.out_h; ++oh) {
          for (int64_t ow = 0; ow < g.out_w; ++ow) {
            const AvgWindow win = avg_window(o, g, oh, ow);
            T acc = 0;
            for (int64_t ih = win.h0; ih < win.h1; ++ih) {
              for (int64_t iw = win.w0; iw < win.w1; ++iw) acc += src[ih * g.in_w + iw];
            }
            yp[p * g.out_plane() + oh * g.out_w + ow] = acc / static_cast<T>(win.divisor);
          }
        }
      }
    });
  });
  if (needs_grad(x)) {
    record(
        out, {x},
        [shape = x.shape(), g, o](const Tensor& gout) {
          Tensor gx = Tensor::zeros(shape, gout.dtype());
          dispatch_dtype(gout.dtype(), [&]<class T>() {
            const T* gp = gout.data<T>();
            T* dx = gx.data<T>();
            parallel_for(g.planes, plane_grain(g), [&](int64_t p0, int64_t p1) {
              for (int64_t p = p0; p < p1; ++p) {
                T* d = dx + p * g.in_plane();
                for (int64_t oh = 0; oh < g.out_h; ++oh) {
                  for (int64_t ow = 0; ow < g.out_w; ++ow) {
                    const AvgWindow win = avg_window(o, g, oh, ow);
                    const T v =
                        gp[p * g.out_plane() + oh * g.out_w + ow] / static_cast<T>(win.divisor);
                    for (int64_t ih = win.h0; ih < win.h1; ++ih) {
                      for (int64_t iw = win.w0; iw < win.w1; ++iw) d[ih * g.in_w + iw] += v;
                    }
                  }
                }
              }
            });
          });
          return Grads{gx};
        },
        op);
  }
  return out;
}

Tensor adaptive_avg_pool2d(const Tensor& x, int64_t out_h, int64_t out_w) {
  const char* op = "adaptive_avg_pool2d";
  PoolGeometry g = pool_geometry(x, op);
  EFFLOW_CHECK(out_h >= 1 && out_w >= 1) << op << ": output size " << out_h << "x" << out_w;
  g.out_h = out_h;
  g.out_w = out_w;
  // Bin i covers [floor(i*in/out), ceil((i+1)*in/out)).
  auto bins = [](int64_t in, int64_t out) {
    std::vector<std::pair<int64_t, int64_t>> b(out);
    for (int64_t i = 0; i < out; ++i) b[i] = {i * in / out, ((i + 1) * in + out - 1) / out};
    return b;
  };
  const auto bins_h = bins(g.in_h, out_h), bins_w = bins(g.in_w, out_w);
  Tensor out = Tensor::empty(pooled_shape(x, out_h, out_w), x.dtype());
  dispatch_dtype(x.dtype(), [&]<class T>() {
    const T* xp = x.data<T>();
    T* yp = out.data<T>();
    parallel_for(g.planes, plane_grain(g), [&](int64_t p0, int64_t p1) {
      for (int64_t p = p0; p < p1; ++p) {
        const T* src = xp + p * g.in_plane();
        for (int64_t oh = 0; oh < out_h; ++oh) {
          const auto [h0, h1] = bins_h[oh];
          for (int64_t ow = 0; ow < out_w; ++ow) {
            const auto [w0, w1] = bins_w[ow];
            T acc = 0;
            for (int64_t ih = h0; ih < h1; ++ih) {
              for (int64_t iw = w0; iw < w1; ++iw) acc += src[ih * g.in_w + iw];
            }
            yp[p * g.out_plane() + oh * out_w + ow] = acc / static_cast<T>((h1 - h0) * (w1 - w0));
          }
        }
      }
    });
  });
  if (needs_grad(x)) {
    record(
        out, {x},
        [shape = x.shape(), g, bins_h, bins_w](const Tensor& gout) {
          Tensor gx = Tensor::zeros(shape, gout.dtype());
          dispatch_dtype(gout.dtype(), [&]<class T>() {
            const T* gp = gout.data<T>();
            T* dx = gx.data<T>();
            parallel_for(g.planes, plane_grain(g), [&](int64_t p0, int64_t p1) {
              for (int64_t p = p0; p < p1; ++p) {
                T* d = dx + p * g.in_plane();
                for (int64_t oh = 0; oh < g.out_h; ++oh) {
                  const auto [h0, h1] = bins_h[oh];
                  for (int64_t ow = 0; ow < g.out_w; ++ow) {
                    const auto [w0, w1] = bins_w[ow];
                    const T v = gp[p * g.out_plane() + oh * g.out_w + ow] /
                                static_cast<T>((h1 - h0) * (w1 - w0));
                    for (int64_t ih = h0; ih < h1; ++ih) {
                      for (int64_t iw = w0; iw < w1; ++iw) d[ih * g.in_w + iw] += v;
                    }
                  }
                }
              }
            });
          });
          return Grads{gx};
        },
        op);
  }
  return out;
}

}  // namespace efflow
