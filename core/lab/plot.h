// PNG figures for reports, drawn with PLplot (Debian's libplplot, cairo driver): lines with an
// optional shaded band (mean +- spread over seeds), labelled points, and bars with error bars.
// A Figure collects series and draws them once, with axes fitted to all of them, a legend
// inside the axes (in the corner with the fewest points) and, on logarithmic axes, tick labels
// at 1-2-5 steps rather than at decades only (a range inside one decade would get one label).
#pragma once

#include <string>
#include <vector>

#include "efflow_export.h"

namespace efflow {

struct PlotSeries {
  std::string name;
  std::vector<double> x, y;
  std::vector<double> low, high;          // optional band (same length as x)
  bool line = true;                       // false: markers only
  std::vector<std::string> point_labels;  // optional, drawn beside each marker
};

class EFFLOW_EXPORT Figure {
 public:
  Figure(std::string title, std::string x_label, std::string y_label)
      : title_(std::move(title)), x_label_(std::move(x_label)), y_label_(std::move(y_label)) {}
  Figure& log_x(bool on = true) {
    log_x_ = on;
    return *this;
  }
  // A logarithmic value axis (bars or lines whose values span decades). Values must be > 0;
  // when one is not, the axis stays linear rather than dropping it.
  Figure& log_y(bool on = true) {
    log_y_ = on;
    return *this;
  }
  Figure& y_range(double lo, double hi) {
    y_lo_ = lo;
    y_hi_ = hi;
    fixed_y_ = true;
    return *this;
  }
  Figure& add(PlotSeries series) {
    series_.push_back(std::move(series));
    return *this;
  }
  // Bars: one per name, with +- error (0 for none); replaces x/y series. Each bar is numbered
  // below the axis and named in the legend, so that long names never overlap.
  Figure& bars(std::vector<std::string> names, std::vector<double> values,
               std::vector<double> errors);
  // Writes the PNG (width x height pixels). UserError naming the path when it cannot.
  void write(const std::string& path, int width = 900, int height = 600) const;

  // Whether the value axis will be drawn logarithmic (log_y and every value > 0).
  bool y_is_log() const;

 private:
  std::string title_, x_label_, y_label_;
  bool log_x_ = false, log_y_ = false, fixed_y_ = false;
  double y_lo_ = 0, y_hi_ = 1;
  std::vector<PlotSeries> series_;
  std::vector<std::string> bar_names_;
  std::vector<double> bar_values_, bar_errors_;
};

// Tick values for a logarithmic axis over [lo, hi] (data units, lo > 0): the decades, then
// 2 and 5 times them, then every integer multiple, until at least 3 fall inside.
EFFLOW_EXPORT std::vector<double> log_axis_ticks(double lo, double hi);

// `text` cut to at most `chars` characters (UTF-8 safe), ending in "..." when cut.
EFFLOW_EXPORT std::string shorten_label(const std::string& text, size_t chars);

}  // namespace efflow
