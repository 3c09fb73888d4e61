#include "efflow/lab/plot.h"

#include <plplot/plplot.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <mutex>

#include "efflow/base/error.h"

namespace efflow {
namespace {

// PLplot keeps global state per stream; one figure at a time.
std::mutex& plplot_mutex() {
  static std::mutex m;
  return m;
}

// Colour map 0: 0 background (white), 1 axes and text (black), 2..11 the series (a palette that
// stays apart in print: tab10), 12 the grid (light grey).
constexpr int kPalette[][3] = {{255, 255, 255}, {0, 0, 0},       {31, 119, 180},  {255, 127, 14},
                               {44, 160, 44},   {214, 39, 40},   {148, 103, 189}, {140, 86, 75},
                               {227, 119, 194}, {127, 127, 127}, {188, 189, 34},  {23, 190, 207},
                               {222, 222, 222}};
constexpr int kSeriesColours = 10;
constexpr int kGridColour = 12;

int series_colour(size_t i) { return 2 + static_cast<int>(i % kSeriesColours); }

}  // namespace

Figure& Figure::bars(std::vector<std::string> names, std::vector<double> values,
                     std::vector<double> errors) {
  bar_names_ = std::move(names);
  bar_values_ = std::move(values);
  bar_errors_ = std::move(errors);
  bar_errors_.resize(bar_values_.size(), 0.0);
  return *this;
}

void Figure::write(const std::string& path, int width, int height) const {
  std::lock_guard<std::mutex> lock(plplot_mutex());
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  if (!parent.empty() && !std::filesystem::is_directory(parent)) {
    throw UserError(path + ": no such folder for the figure");
  }
  auto tx = [&](double x) { return log_x_ ? std::log10(x) : x; };
  double x_lo = std::numeric_limits<double>::infinity(), x_hi = -x_lo;
  double y_lo = x_lo, y_hi = -x_lo;
  const bool bar_chart = !bar_values_.empty();
  // Log bars: values as log10, the bars rising from the decade below the smallest value.
  const bool log_bars =
      bar_chart && log_y_ &&
      std::all_of(bar_values_.begin(), bar_values_.end(), [](double v) { return v > 0; });
  auto ty = [&](double v) { return log_bars ? std::log10(std::max(v, 1e-300)) : v; };
  double bar_base = 0;
  if (bar_chart) {
    x_lo = -0.5;
    x_hi = static_cast<double>(bar_values_.size()) - 0.5;
    if (log_bars) {
      bar_base = std::floor(ty(*std::min_element(bar_values_.begin(), bar_values_.end())));
    }
    y_lo = bar_base;
    for (size_t i = 0; i < bar_values_.size(); ++i) {
      y_hi = std::max(y_hi, ty(bar_values_[i] + bar_errors_[i]));
    }
  }
  for (const PlotSeries& s : series_) {
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (log_x_ && s.x[i] <= 0) continue;
      x_lo = std::min(x_lo, tx(s.x[i]));
      x_hi = std::max(x_hi, tx(s.x[i]));
      y_lo = std::min(y_lo, s.low.empty() ? s.y[i] : s.low[i]);
      y_hi = std::max(y_hi, s.high.empty() ? s.y[i] : s.high[i]);
    }
  }
  if (!std::isfinite(x_lo)) x_lo = 0, x_hi = 1;
  if (!std::isfinite(y_lo)) y_lo = 0, y_hi = 1;
  if (fixed_y_) y_lo = y_lo_, y_hi = y_hi_;
  if (x_hi - x_lo < 1e-9) x_lo -= 0.5, x_hi += 0.5;
  if (y_hi - y_lo < 1e-9) y_hi = y_lo + 1;
  const double x_pad = 0.04 * (x_hi - x_lo), y_pad = 0.05 * (y_hi - y_lo);

  plsdev("pngcairo");
  plsfnam(path.c_str());
  const std::string geometry = std::to_string(width) + "x" + std::to_string(height);
  plsetopt("geometry", geometry.c_str());
  PLINT r[std::size(kPalette)], g[std::size(kPalette)], b[std::size(kPalette)];
  for (size_t i = 0; i < std::size(kPalette); ++i) {
    r[i] = kPalette[i][0];
    g[i] = kPalette[i][1];
    b[i] = kPalette[i][2];
  }
  plscmap0(r, g, b, static_cast<PLINT>(std::size(kPalette)));
  plinit();
  pladv(0);
  // The legend sits right of the axes.
  plvpor(0.09, series_.empty() ? 0.96 : 0.70, 0.13, 0.90);
  const double wx_lo = x_lo - x_pad, wx_hi = x_hi + x_pad;
  plwind(wx_lo, wx_hi, y_lo - y_pad, y_hi + y_pad);
  // The grid in light grey first, then the frame: b/c frame, n numbers, s/t ticks, g grid,
  // l log scale, f plain numbers on it, v upright y numbers.
  plcol0(kGridColour);
  plbox(bar_chart ? "" : (log_x_ ? "lg" : "g"), 0, 0, "g", 0, 0);
  plcol0(1);
  plbox(bar_chart ? "bc" : (log_x_ ? "bcnstlf" : "bcnst"), 0, 0, log_bars ? "bcnstvlf" : "bcnstv",
        0, 0);
  pllab(x_label_.c_str(), y_label_.c_str(), title_.c_str());

  if (bar_chart) {
    for (size_t i = 0; i < bar_values_.size(); ++i) {
      const double x = static_cast<double>(i), w = 0.35, v = ty(bar_values_[i]);
      PLFLT bx[4] = {x - w, x - w, x + w, x + w}, by[4] = {bar_base, v, v, bar_base};
      plcol0(series_colour(i));
      plfill(4, bx, by);
      plcol0(1);
      if (bar_errors_[i] > 0) {
        const double low = bar_values_[i] - bar_errors_[i];
        PLFLT ex[1] = {x}, lo[1] = {log_bars && low <= 0 ? bar_base : ty(low)},
              hi[1] = {ty(bar_values_[i] + bar_errors_[i])};
        plerry(1, ex, lo, hi);
      }
      plschr(0, 0.7);
      plmtex("b", 1.2 + 1.1 * static_cast<double>(i % 2), (x - wx_lo) / (wx_hi - wx_lo), 0.5,
             bar_names_[i].c_str());
      plschr(0, 1.0);
    }
  }
  for (size_t k = 0; k < series_.size(); ++k) {
    const PlotSeries& s = series_[k];
    std::vector<PLFLT> x, y, lo, hi;
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (log_x_ && s.x[i] <= 0) continue;
      x.push_back(tx(s.x[i]));
      y.push_back(s.y[i]);
      if (!s.low.empty()) lo.push_back(s.low[i]), hi.push_back(s.high[i]);
    }
    const int colour = series_colour(k);
    if (!lo.empty() && x.size() > 1) {
      // The band: its outline (low forwards, high backwards), filled translucent.
      std::vector<PLFLT> px(x), py(lo);
      for (size_t i = x.size(); i-- > 0;) px.push_back(x[i]), py.push_back(hi[i]);
      plscol0a(colour, kPalette[colour][0], kPalette[colour][1], kPalette[colour][2], 0.2);
      plcol0(colour);
      plfill(static_cast<PLINT>(px.size()), px.data(), py.data());
      plscol0a(colour, kPalette[colour][0], kPalette[colour][1], kPalette[colour][2], 1.0);
    }
    plcol0(colour);
    plwidth(2);
    if (s.line && x.size() > 1) plline(static_cast<PLINT>(x.size()), x.data(), y.data());
    plpoin(static_cast<PLINT>(x.size()), x.data(), y.data(), 17);
    plwidth(1);
    // Point labels on the side of the point that faces the middle, so that none is clipped.
    const double middle = 0.5 * (wx_lo + wx_hi);
    plschr(0, 0.6);
    for (size_t i = 0; i < s.point_labels.size() && i < x.size(); ++i) {
      plptex(x[i], y[i], 1, 0, x[i] > middle ? 1.1 : -0.1, s.point_labels[i].c_str());
    }
    plschr(0, 1.0);
    // The legend: the series' names in their colours, right of the axes, top down.
    plschr(0, 0.75);
    plmtex("rv", 1.5, 1.0 - 0.055 * static_cast<double>(k), 0.0, ("- " + s.name).c_str());
    plschr(0, 1.0);
  }
  plend();
  if (!std::filesystem::exists(path)) throw UserError(path + ": PLplot did not write the figure");
}

}  // namespace efflow
