// Register-blocked kernels for 1-D convolutions, read straight from the padded batch-innermost
// ("TB") layout of ops_conv.cc: no im2col matrix and no GEMM packing.
//
// In TB layout a channel's padded row holds position p of sample b at p * nb + b, so for stride
// 1 the tap k of every output column j = t * nb + b reads xp[c][j + k * dilation * nb]: one
// contiguous run per (channel, tap). A strided convolution reads such a run of the batch per
// output position (ColumnRuns). A GEMM on the unfolded matrix copies every input value K times into
// im2col and once more into its packed panels; at the UNet's widths (16-64 channels) those copies
// cost as much as the products (benchmarks/results/train_step.md). These kernels keep a tile of the
// result in registers and read the runs directly instead.
//
// Vectors are GCC's generic vectors at the widest size the target has (AVX-512, AVX or SSE), so
// the same source builds for any -march; the tile sizes follow the register count. Every
// result element is summed in one fixed order whatever the thread count, so results do not
// depend on it. Internal to core/tensor.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <limits>

#include "efflow/tensor/product_count.h"
#include "efflow/tensor/simd.h"
#include "efflow/tensor/threads.h"

namespace efflow::detail {

// The output tile of correlate_taps: kTileRows rows of weights times kTileVectors vectors of
// columns (AVX-512: 8 x 3 vectors, 24 accumulators of 32 registers).
inline constexpr int kTileRows = kSimdRegisters >= 32 ? 8 : 4;
inline constexpr int kTileVectors = 3;

// Elements a correlate_taps input must have readable past its last row's columns (the last tile
// of columns reads a whole tile).
template <class T>
constexpr int64_t correlate_slack() {
  return int64_t{kTileVectors} * Simd<T>::kLanes;
}

// Where correlate_taps finds weight (row m, channel c, tap k): at
// at + m * row + c * channel + k * tap. A [Cout, Cin, K] convolution weight is read in place
// either way round: by output channel (row = Cin K, channel = K, tap = 1) or, for the data
// gradient, transposed with its taps reversed (row = K, channel = Cin K, tap = -1, `at` on the
// last tap).
template <class T>
struct TapWeights {
  const T* at;
  int64_t row, channel, tap;
};

// One tile over the taps [tap_begin, tap_end) (the others read only zeros).
template <class T, int kRows>
void correlate_tile(const T* x, int64_t x_row, int64_t channels, int64_t tap_begin, int64_t tap_end,
                    int64_t tap_stride, const TapWeights<T>& w, int64_t columns, int64_t rows,
                    const T* bias, T* y, int64_t y_row) {
  using S = Simd<T>;
  using Vec = typename S::Vec;
  constexpr int kV = kTileVectors, kL = S::kLanes;
  // Rows past the last repeat it: computed, never stored.
  const T* wr[kRows];
  for (int i = 0; i < kRows; ++i) wr[i] = w.at + std::min<int64_t>(i, rows - 1) * w.row;
  Vec acc[kRows][kV];
  for (int i = 0; i < kRows; ++i)
    for (int v = 0; v < kV; ++v) acc[i][v] = Vec{};
  for (int64_t c = 0; c < channels; ++c) {
    const T* xc = x + c * x_row;
    for (int64_t k = tap_begin; k < tap_end; ++k) {
      const T* xk = xc + k * tap_stride;
      const int64_t at = c * w.channel + k * w.tap;
      Vec xv[kV];
      for (int v = 0; v < kV; ++v) xv[v] = S::load(xk + v * kL);
      for (int i = 0; i < kRows; ++i) {
        const Vec b = S::splat(wr[i][at]);
        for (int v = 0; v < kV; ++v) acc[i][v] += b * xv[v];
      }
    }
  }
  const int64_t live_rows = std::min<int64_t>(kRows, rows);
  for (int64_t i = 0; i < live_rows; ++i) {
    if (bias) {
      const Vec b = S::splat(bias[i]);
      for (int v = 0; v < kV; ++v) acc[i][v] += b;
    }
    T* yi = y + i * y_row;
    if (columns >= kV * kL) {
      for (int v = 0; v < kV; ++v) S::store(yi + v * kL, acc[i][v]);
    } else {  // the last, partial tile of columns
      T tail[kV * kL];
      for (int v = 0; v < kV; ++v) S::store(tail + v * kL, acc[i][v]);
      std::copy(tail, tail + columns, yi);
    }
  }
}

// How the columns of a correlation map to the input's: in `runs` runs of `run` columns, run t of
// the output starting at column t * output_step and reading run t of the input from column
// t * input_step on. A strided convolution in TB layout has one run per output position (run =
// the batch, input_step = stride x batch); a stride-1 one is a single run of all its columns.
struct ColumnRuns {
  int64_t runs = 1, run = 0, input_step = 0, output_step = 0;
  static ColumnRuns single(int64_t columns) { return {1, columns, 0, 0}; }
};

// y[m][t * output_step + j] = bias[m] + sum over c < channels, k < taps of weight(m, c, k) *
// x[c * x_row + k * tap_stride + t * input_step + j], for m < rows, t < runs, j < run; y is
// [rows, y_row]. x must have correlate_slack<T>() readable elements after the last one a run
// reads. bias may be null.
//
// Only the columns [nonzero_begin, nonzero_end) of x's rows may hold anything but zeros (a
// padded input's interior): a tile skips the taps that read none of them. Near the ends of
// short sequences that is a good part of the work (T = 4 with 5 taps: a fifth).
template <class T>
void correlate_taps(const T* x, int64_t x_row, int64_t channels, int64_t taps, int64_t tap_stride,
                    const TapWeights<T>& w, int64_t rows, const T* bias, const ColumnRuns& columns,
                    T* y, int64_t y_row, int64_t nonzero_begin = 0,
                    int64_t nonzero_end = std::numeric_limits<int64_t>::max()) {
  const int64_t tile = kTileVectors * Simd<T>::kLanes;
  const int64_t tiles_per_run = (columns.run + tile - 1) / tile;
  const int64_t tiles = columns.runs * tiles_per_run;
  count_multiply_adds(rows * channels * taps * columns.runs * columns.run);
  const int64_t work_per_tile = rows * channels * taps * tile;
  parallel_for(
      tiles, std::max<int64_t>(1, (int64_t{1} << 18) / std::max<int64_t>(1, work_per_tile)),
      [&](int64_t t0, int64_t t1) {
        for (int64_t t = t0; t < t1; ++t) {
          const int64_t run = t / tiles_per_run, j = t % tiles_per_run * tile;
          const int64_t live = std::min(tile, columns.run - j);
          const int64_t first = run * columns.input_step + j;  // the tile reads [first, + tile)
          const T* xt = x + first;
          T* yt = y + run * columns.output_step + j;
          // Taps whose window [first + k tap_stride, + tile) meets the nonzero columns.
          int64_t k0 = 0, k1 = taps;
          while (k0 < k1 && first + k0 * tap_stride + tile <= nonzero_begin) ++k0;
          while (k1 > k0 && first + (k1 - 1) * tap_stride >= nonzero_end) --k1;
          for (int64_t m = 0; m < rows; m += kTileRows) {
            TapWeights<T> wm = w;
            wm.at += m * w.row;
            correlate_tile<T, kTileRows>(xt, x_row, channels, k0, k1, tap_stride, wm, live,
                                         rows - m, bias ? bias + m : nullptr, yt + m * y_row,
                                         y_row);
          }
        }
      });
}

// The weight-gradient tile: kG rows of the output gradient against kX (channel, tap) rows of the
// input, summed over the columns in vectors.
inline constexpr int kGradRows = kSimdRegisters >= 32 ? 4 : 2;
inline constexpr int kGradTaps = 6;

template <class T, int kG, int kX>
void tap_gradient_tile(const T* g, int64_t g_row, const T* const* xr, const ColumnRuns& columns,
                       int64_t rows, int64_t xrows, T* dw, int64_t dw_row, bool accumulate) {
  using S = Simd<T>;
  using Vec = typename S::Vec;
  constexpr int kL = S::kLanes;
  Vec acc[kG][kX];
  for (int i = 0; i < kG; ++i)
    for (int r = 0; r < kX; ++r) acc[i][r] = Vec{};
  T tail[kG][kX] = {};  // the runs' last columns that fill no vector
  const int64_t body = columns.run / kL * kL;
  for (int64_t t = 0; t < columns.runs; ++t) {
    const T* gt = g + t * columns.output_step;
    const int64_t xt = t * columns.input_step;
    for (int64_t j = 0; j < body; j += kL) {
      Vec gv[kG];
      for (int i = 0; i < kG; ++i) gv[i] = S::load(gt + i * g_row + j);
      for (int r = 0; r < kX; ++r) {
        const Vec xv = S::load(xr[r] + xt + j);
        for (int i = 0; i < kG; ++i) acc[i][r] += gv[i] * xv;
      }
    }
    for (int64_t j = body; j < columns.run; ++j) {
      for (int i = 0; i < kG; ++i)
        for (int r = 0; r < kX; ++r) tail[i][r] += gt[i * g_row + j] * xr[r][xt + j];
    }
  }
  for (int64_t i = 0; i < std::min<int64_t>(kG, rows); ++i) {
    for (int64_t r = 0; r < std::min<int64_t>(kX, xrows); ++r) {
      const T s = S::sum(acc[i][r]) + tail[i][r];
      T& d = dw[i * dw_row + r];
      d = accumulate ? d + s : s;
    }
  }
}

// dw[m][c * taps + k] (+)= sum over t < runs, j < run of g[m * g_row + t * output_step + j] *
// x[c * x_row + k * tap_stride + t * input_step + j], for m < rows: the weight gradient of
// correlate_taps, in the layout of a [rows, channels, taps] weight.
template <class T>
void correlate_taps_weight_grad(const T* g, int64_t g_row, int64_t rows, const T* x, int64_t x_row,
                                int64_t channels, int64_t taps, int64_t tap_stride,
                                const ColumnRuns& columns, T* dw, bool accumulate) {
  const int64_t depth = channels * taps;
  const int64_t row_blocks = (rows + kGradRows - 1) / kGradRows;
  const int64_t depth_blocks = (depth + kGradTaps - 1) / kGradTaps;
  const int64_t all_columns = columns.runs * columns.run;
  count_multiply_adds(rows * depth * all_columns);
  const int64_t work_per_block = kGradRows * kGradTaps * all_columns;
  parallel_for(row_blocks * depth_blocks,
               std::max<int64_t>(1, (int64_t{1} << 18) / std::max<int64_t>(1, work_per_block)),
               [&](int64_t b0, int64_t b1) {
                 for (int64_t blk = b0; blk < b1; ++blk) {
                   const int64_t m = blk / depth_blocks * kGradRows;
                   const int64_t r0 = blk % depth_blocks * kGradTaps;
                   const int64_t live_rows = std::min<int64_t>(kGradRows, rows - m);
                   const int64_t live_depth = std::min<int64_t>(kGradTaps, depth - r0);
                   // Rows past the end repeat the last one: read, never written.
                   const T* xr[kGradTaps];
                   for (int64_t r = 0; r < kGradTaps; ++r) {
                     const int64_t rr = r0 + std::min(r, live_depth - 1);
                     xr[r] = x + rr / taps * x_row + rr % taps * tap_stride;
                   }
                   if (live_rows == kGradRows) {
                     tap_gradient_tile<T, kGradRows, kGradTaps>(
                         g + m * g_row, g_row, xr, columns, live_rows, live_depth,
                         dw + m * depth + r0, depth, accumulate);
                   } else {
                     // Fewer rows left than a tile: one row at a time.
                     for (int64_t i = 0; i < live_rows; ++i) {
                       tap_gradient_tile<T, 1, kGradTaps>(g + (m + i) * g_row, g_row, xr, columns,
                                                          1, live_depth, dw + (m + i) * depth + r0,
                                                          depth, accumulate);
                     }
                   }
                 }
               });
}

}  // namespace efflow::detail
