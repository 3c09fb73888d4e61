#include "efflow/lab/plot.h"

#include <plplot/plplot.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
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
// Legend entries are cut to this many characters: at the legend's text size about 60% of a
// 900-pixel-wide figure, so that the legend stays inside the axes.
constexpr size_t kLegendChars = 52;
constexpr double kLegendTextScale = 0.75;
constexpr size_t kMostMarkers = 40;

int series_colour(size_t i) { return 2 + static_cast<int>(i % kSeriesColours); }

std::string tick_text(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

// The corner of the axes (in window fractions) that covers the fewest of `points`: where the
// legend hides the least data. Preference on ties: top right, top left, bottom right, bottom
// left.
std::pair<PLINT, size_t> emptiest_corner(const std::vector<std::array<double, 2>>& points,
                                         double width, double height) {
  const PLINT corners[4] = {PL_POSITION_TOP | PL_POSITION_RIGHT, PL_POSITION_TOP | PL_POSITION_LEFT,
                            PL_POSITION_BOTTOM | PL_POSITION_RIGHT,
                            PL_POSITION_BOTTOM | PL_POSITION_LEFT};
  int best = 0;
  size_t best_count = std::numeric_limits<size_t>::max();
  for (int c = 0; c < 4; ++c) {
    const bool right = corners[c] & PL_POSITION_RIGHT, top = corners[c] & PL_POSITION_TOP;
    size_t count = 0;
    for (const auto& [u, v] : points) {
      const bool in_x = right ? u > 1 - width : u < width;
      const bool in_y = top ? v > 1 - height : v < height;
      count += in_x && in_y;
    }
    if (count < best_count) best = c, best_count = count;
  }
  return {corners[best], best_count};
}

// An axis' ticks in window coordinates (log10 of the value on a log axis) and their labels.
struct Ticks {
  std::vector<double> at;
  std::vector<std::string> text;
};

// Linear ticks at a 1-2-5 step giving about 6 over [lo, hi].
Ticks linear_ticks(double lo, double hi) {
  Ticks t;
  const double raw = (hi - lo) / 6;
  if (!(raw > 0) || !std::isfinite(raw)) return t;
  const double decade = std::pow(10.0, std::floor(std::log10(raw)));
  double step = decade * 10;
  for (double m : {1.0, 2.0, 5.0}) {
    if (m * decade >= raw) {
      step = m * decade;
      break;
    }
  }
  for (double k = std::ceil(lo / step); k * step <= hi + 1e-9 * step; ++k) {
    const double v = std::abs(k) < 0.5 ? 0.0 : k * step;  // never "-0"
    t.at.push_back(v);
    t.text.push_back(tick_text(v));
  }
  return t;
}

Ticks log_ticks(double lo, double hi) {
  Ticks t;
  for (double v : log_axis_ticks(std::pow(10.0, lo), std::pow(10.0, hi))) {
    t.at.push_back(std::log10(v));
    t.text.push_back(tick_text(v));
  }
  return t;
}

}  // namespace

std::vector<double> log_axis_ticks(double lo, double hi) {
  std::vector<double> ticks;
  if (!(lo > 0) || !(hi >= lo) || !std::isfinite(hi)) return ticks;
  const int first = static_cast<int>(std::floor(std::log10(lo))) - 1;
  const int last = static_cast<int>(std::ceil(std::log10(hi))) + 1;
  for (const std::vector<int>& steps :
       {std::vector<int>{1}, {1, 2, 5}, {1, 2, 3, 4, 5, 6, 7, 8, 9}}) {
    ticks.clear();
    for (int e = first; e <= last && e - first < 400; ++e) {
      for (int m : steps) {
        // Divided for negative exponents, so that 7 x 10^-1 is the double nearest 0.7.
        const double v = e >= 0 ? m * std::pow(10.0, e) : m / std::pow(10.0, -e);
        // A little slack, so that an axis ending on 10 keeps its label.
        if (v >= lo * (1 - 1e-9) && v <= hi * (1 + 1e-9)) ticks.push_back(v);
      }
    }
    if (ticks.size() >= 3) break;
  }
  return ticks;
}

std::string shorten_label(const std::string& text, size_t chars) {
  // Counted in code points: a UTF-8 continuation byte is 10xxxxxx.
  size_t count = 0, cut = text.size();
  for (size_t i = 0; i < text.size(); ++i) {
    if ((static_cast<unsigned char>(text[i]) & 0xC0) == 0x80) continue;
    if (count == (chars > 3 ? chars - 3 : 0)) cut = std::min(cut, i);
    ++count;
  }
  return count <= chars ? text : text.substr(0, cut) + "...";
}

Figure& Figure::bars(std::vector<std::string> names, std::vector<double> values,
                     std::vector<double> errors) {
  bar_names_ = std::move(names);
  bar_values_ = std::move(values);
  bar_errors_ = std::move(errors);
  bar_errors_.resize(bar_values_.size(), 0.0);
  return *this;
}

bool Figure::y_is_log() const {
  if (!log_y_) return false;
  bool any = false;
  for (double v : bar_values_) {
    if (!(v > 0)) return false;
    any = true;
  }
  for (const PlotSeries& s : series_) {
    for (double v : s.y) {
      if (!(v > 0)) return false;
      any = true;
    }
  }
  return any;
}

void Figure::write(const std::string& path, int width, int height) const {
  std::lock_guard<std::mutex> lock(plplot_mutex());
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  if (!parent.empty() && !std::filesystem::is_directory(parent)) {
    throw UserError(path + ": no such folder for the figure");
  }
  const bool bar_chart = !bar_values_.empty();
  const bool log_y = y_is_log();
  auto tx = [&](double x) { return log_x_ ? std::log10(x) : x; };
  // Values on a log axis as log10; a band's lower edge at or below 0 sits at the axis' floor.
  double y_floor = std::numeric_limits<double>::infinity();
  if (log_y) {
    for (double v : bar_values_) y_floor = std::min(y_floor, v);
    for (const PlotSeries& s : series_) {
      for (double v : s.y) y_floor = std::min(y_floor, v);
    }
    y_floor /= 2;
  }
  auto ty = [&](double v) { return log_y ? std::log10(std::max(v, y_floor)) : v; };
  double x_lo = std::numeric_limits<double>::infinity(), x_hi = -x_lo;
  double y_lo = x_lo, y_hi = -x_lo;
  double bar_base = 0;
  if (bar_chart) {
    x_lo = -0.5;
    x_hi = static_cast<double>(bar_values_.size()) - 0.5;
    // Log bars rise from the decade below the smallest value.
    if (log_y) bar_base = std::floor(ty(*std::min_element(bar_values_.begin(), bar_values_.end())));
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
      y_lo = std::min(y_lo, ty(s.low.empty() ? s.y[i] : s.low[i]));
      y_hi = std::max(y_hi, ty(s.high.empty() ? s.y[i] : s.high[i]));
    }
  }
  if (!std::isfinite(x_lo)) x_lo = 0, x_hi = 1;
  if (!std::isfinite(y_lo)) y_lo = 0, y_hi = 1;
  if (fixed_y_ && !log_y) y_lo = y_lo_, y_hi = y_hi_;
  // One value (a run evaluated once, at its last step): a range around it of its own scale.
  auto widen = [](double& lo, double& hi) {
    if (hi - lo > 1e-12 * std::max(1.0, std::abs(hi))) return;
    const double half = lo == 0 ? 0.5 : 0.1 * std::abs(lo);
    lo -= half, hi += half;
  };
  widen(x_lo, x_hi);
  widen(y_lo, y_hi);
  // A log axis spans at least a factor of 3, so that it carries several tick labels.
  if (log_y && y_hi - y_lo < 0.5) {
    const double mid = 0.5 * (y_lo + y_hi);
    y_lo = mid - 0.25, y_hi = mid + 0.25;
  }
  if (log_x_ && !bar_chart && x_hi - x_lo < 0.5) {
    const double mid = 0.5 * (x_lo + x_hi);
    x_lo = mid - 0.25, x_hi = mid + 0.25;
  }
  const double x_pad = 0.04 * (x_hi - x_lo), y_pad = 0.05 * (y_hi - y_lo);
  const double wx_lo = x_lo - x_pad, wx_hi = x_hi + x_pad;
  // The legend's size in viewport fractions: rows shrink when there are many entries, so that
  // the legend stays inside the axes.
  const size_t entries = bar_chart ? bar_values_.size() : series_.size();
  const double text_scale =
      entries > 8 ? std::max(0.45, kLegendTextScale * 8.0 / static_cast<double>(entries))
                  : kLegendTextScale;
  // Rows measured on the cairo driver's output: about 30 pixels at the default scale, 0.068 of
  // a 600-pixel figure's axes.
  const double legend_height =
      0.04 + 0.068 * text_scale / kLegendTextScale * static_cast<double>(entries);
  std::vector<std::string> legend_text;
  for (size_t i = 0; i < bar_names_.size() && bar_chart; ++i) {
    legend_text.push_back(
        shorten_label(std::to_string(i + 1) + ": " + bar_names_[i], kLegendChars));
  }
  for (const PlotSeries& series : series_) {
    legend_text.push_back(shorten_label(series.name, kLegendChars));
  }
  size_t longest = 0;
  for (const std::string& t : legend_text) longest = std::max(longest, t.size());
  const double legend_width =
      0.1 + 0.0105 * text_scale / kLegendTextScale * static_cast<double>(longest);
  // Where the data is (window coordinates; lines sampled between their points), for the
  // legend's corner.
  std::vector<std::array<double, 2>> data;
  for (size_t i = 0; i < bar_values_.size(); ++i) {
    for (double f = 0; f <= 1.0; f += 0.1) {
      for (double dx : {-0.35, 0.0, 0.35}) {
        data.push_back(
            {static_cast<double>(i) + dx, bar_base + f * (ty(bar_values_[i]) - bar_base)});
      }
    }
  }
  for (const PlotSeries& series : series_) {
    std::vector<std::array<double, 2>> points;
    for (size_t i = 0; i < series.x.size(); ++i) {
      if (!(log_x_ && series.x[i] <= 0)) points.push_back({tx(series.x[i]), ty(series.y[i])});
    }
    for (size_t i = 0; i < points.size(); ++i) {
      data.push_back(points[i]);
      for (double f = 0.1; f < 1.0 && series.line && i + 1 < points.size(); f += 0.1) {
        data.push_back({points[i][0] + f * (points[i + 1][0] - points[i][0]),
                        points[i][1] + f * (points[i + 1][1] - points[i][1])});
      }
    }
  }
  const double wy_lo = bar_chart ? y_lo : y_lo - y_pad;
  double wy_hi = y_hi + y_pad;
  auto legend_corner = [&] {
    std::vector<std::array<double, 2>> fractions;
    for (const auto& [x, y] : data) {
      fractions.push_back({(x - wx_lo) / (wx_hi - wx_lo), (y - wy_lo) / (wy_hi - wy_lo)});
    }
    return emptiest_corner(fractions, legend_width, legend_height);
  };
  auto [corner, covered] = legend_corner();
  // Bars fill the axes from below, and lines may pass through every corner: then the legend
  // gets room above the data (not on a fixed range such as a success rate's 0..1).
  if (!legend_text.empty() && covered > 0 && (bar_chart || !fixed_y_ || log_y)) {
    wy_hi = wy_lo + (wy_hi - wy_lo) / std::max(0.4, 1 - legend_height);
    corner = legend_corner().first;
  }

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
  // Every axis gets its ticks and labels from here (linear_ticks, log_ticks), not from PLplot:
  // PLplot labels a log axis at decades only, and the width of the y labels is needed to keep
  // the y title clear of them.
  const bool custom_x = log_x_ && !bar_chart;
  const Ticks x_ticks = bar_chart  ? Ticks{}
                        : custom_x ? log_ticks(x_lo - x_pad, x_hi + x_pad)
                                   : linear_ticks(x_lo - x_pad, x_hi + x_pad);
  const Ticks y_ticks = log_y ? log_ticks(wy_lo, wy_hi) : linear_ticks(wy_lo, wy_hi);
  size_t y_chars = 1;
  for (const std::string& t : y_ticks.text) y_chars = std::max(y_chars, t.size());
  // Pixels at PLplot's default text size in the cairo driver: a digit about 10.5 wide, a line
  // of text about 15 high (what `disp` of plmtex counts in).
  constexpr double kDigitPx = 10.5, kLinePx = 15.0;
  const double left_px = 0.8 * kLinePx + static_cast<double>(y_chars) * kDigitPx + 2.8 * kLinePx;

  plinit();
  pladv(0);
  plvpor(std::max(0.06, left_px / width), 0.97, 0.13, 0.90);
  plwind(wx_lo, wx_hi, wy_lo, wy_hi);
  auto frac_x = [&](double x) { return (x - wx_lo) / (wx_hi - wx_lo); };
  auto frac_y = [&](double y) { return (y - wy_lo) / (wy_hi - wy_lo); };

  plcol0(kGridColour);
  for (double t : x_ticks.at) pljoin(t, wy_lo, t, wy_hi);
  for (double t : y_ticks.at) pljoin(wx_lo, t, wx_hi, t);
  plcol0(1);
  plbox("bc", 0, 0, "bc", 0, 0);
  const double tick_x = 0.012 * (wy_hi - wy_lo), tick_y = 0.008 * (wx_hi - wx_lo);
  for (size_t i = 0; i < x_ticks.at.size(); ++i) {
    const double t = x_ticks.at[i];
    pljoin(t, wy_lo, t, wy_lo + tick_x);
    pljoin(t, wy_hi, t, wy_hi - tick_x);
    plmtex("b", 1.6, frac_x(t), 0.5, x_ticks.text[i].c_str());
  }
  for (size_t i = 0; i < y_ticks.at.size(); ++i) {
    const double t = y_ticks.at[i];
    pljoin(wx_lo, t, wx_lo + tick_y, t);
    pljoin(wx_hi, t, wx_hi - tick_y, t);
    plmtex("lv", 0.8, frac_y(t), 1.0, y_ticks.text[i].c_str());
  }
  const std::string x_label = x_label_ + (custom_x ? " (log scale)" : "");
  const std::string y_label = y_label_ + (log_y ? " (log scale)" : "");
  plmtex("b", 3.4, 0.5, 0.5, x_label.c_str());
  // `disp` counts to the title's baseline, and its letters reach a line towards the axis.
  plmtex("l", 0.8 + static_cast<double>(y_chars) * kDigitPx / kLinePx + 1.7, 0.5, 0.5,
         y_label.c_str());
  // The title shrinks when long, so that it stays on the image.
  const double title_scale = std::min(1.05, 70.0 / std::max<double>(40, title_.size()));
  plschr(0, title_scale);
  plmtex("t", 1.6, 0.5, 0.5, title_.c_str());
  plschr(0, 1.0);

  if (bar_chart) {
    for (size_t i = 0; i < bar_values_.size(); ++i) {
      const double x = static_cast<double>(i), w = 0.35, v = ty(bar_values_[i]);
      PLFLT bx[4] = {x - w, x - w, x + w, x + w}, by[4] = {bar_base, v, v, bar_base};
      plcol0(series_colour(i));
      plfill(4, bx, by);
      plcol0(1);
      if (bar_errors_[i] > 0) {
        const double low = bar_values_[i] - bar_errors_[i];
        PLFLT ex[1] = {x}, lo[1] = {log_y && low <= 0 ? bar_base : ty(low)},
              hi[1] = {ty(bar_values_[i] + bar_errors_[i])};
        plerry(1, ex, lo, hi);
      }
      // Numbers under the bars; the names are in the legend.
      plmtex("b", 1.3, frac_x(x), 0.5, std::to_string(i + 1).c_str());
    }
  }
  for (size_t k = 0; k < series_.size(); ++k) {
    const PlotSeries& s = series_[k];
    std::vector<PLFLT> x, y, lo, hi;
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (log_x_ && s.x[i] <= 0) continue;
      x.push_back(tx(s.x[i]));
      y.push_back(ty(s.y[i]));
      if (!s.low.empty()) lo.push_back(ty(s.low[i])), hi.push_back(ty(s.high[i]));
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
    // Markers where they can be told apart; a dense curve (a loss logged every 100 steps) is
    // its line.
    if (!s.line || x.size() <= kMostMarkers) {
      plpoin(static_cast<PLINT>(x.size()), x.data(), y.data(), 17);
    }
    plwidth(1);
    // Point labels on the side of the point that faces the middle, so that none is clipped.
    const double middle = 0.5 * (wx_lo + wx_hi);
    plschr(0, 0.6);
    for (size_t i = 0; i < s.point_labels.size() && i < x.size(); ++i) {
      plptex(x[i], y[i], 1, 0, x[i] > middle ? 1.1 : -0.1, s.point_labels[i].c_str());
    }
    plschr(0, 1.0);
  }

  // The legend, inside the axes on a white ground, in the corner that hides the least data.
  const size_t n = legend_text.size();
  if (n > 0) {
    std::vector<PLINT> opt(n), text_colours(n, 1), colours(n), patterns(n, 0), styles(n, 1),
        numbers(n, 1);
    std::vector<PLFLT> box_scales(n, 0.8), widths(n, 2.0), symbol_scales(n, 1.6),
        box_widths(n, 1.0);
    std::vector<const char*> text(n), symbols(n, "#(850)");
    for (size_t i = 0; i < n; ++i) {
      colours[i] = series_colour(i);
      text[i] = legend_text[i].c_str();
      opt[i] = bar_chart         ? PL_LEGEND_COLOR_BOX
               : series_[i].line ? PL_LEGEND_LINE
                                 : PL_LEGEND_SYMBOL;
    }
    PLFLT legend_w = 0, legend_h = 0;
    plschr(0, 1.0);
    pllegend(&legend_w, &legend_h, PL_LEGEND_BACKGROUND | PL_LEGEND_BOUNDING_BOX,
             PL_POSITION_INSIDE | PL_POSITION_VIEWPORT | corner, 0.015, 0.02, 0.05, 0, 1, 1, 0, 0,
             static_cast<PLINT>(n), opt.data(), 1.0, text_scale,
             2.0 * text_scale / kLegendTextScale, 0.0, text_colours.data(), text.data(),
             colours.data(), patterns.data(), box_scales.data(), box_widths.data(), colours.data(),
             styles.data(), widths.data(), colours.data(), symbol_scales.data(), numbers.data(),
             symbols.data());
  }
  plend();
  if (!std::filesystem::exists(path)) throw UserError(path + ": PLplot did not write the figure");
}

}  // namespace efflow
