// PNG figures for reports, drawn with PLplot (Debian's libplplot, cairo driver): lines with an
// optional shaded band (mean +- spread over seeds), labelled points, and bars with error bars.
// A Figure collects series and draws them once, with axes fitted to all of them.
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
  // A logarithmic value axis for bar charts whose bars span decades (values must be > 0).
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
  // Bars: one per name, with +- error (0 for none); replaces x/y series.
  Figure& bars(std::vector<std::string> names, std::vector<double> values,
               std::vector<double> errors);
  // Writes the PNG (width x height pixels). UserError naming the path when it cannot.
  void write(const std::string& path, int width = 900, int height = 600) const;

 private:
  std::string title_, x_label_, y_label_;
  bool log_x_ = false, log_y_ = false, fixed_y_ = false;
  double y_lo_ = 0, y_hi_ = 1;
  std::vector<PlotSeries> series_;
  std::vector<std::string> bar_names_;
  std::vector<double> bar_values_, bar_errors_;
};

}  // namespace efflow
