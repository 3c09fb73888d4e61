// The well-formed fixture library: test_widget/adder (one parameter of every type) and
// test_widget/multiplier.
#include <memory>

#include "efflow/registry/plugin_abi.h"
#include "test_widget.h"

namespace {

using efflow::Params;
using efflow::ParamType;
using efflow::testing::TestWidget;

class Adder : public TestWidget {
 public:
  explicit Adder(const Params& p)
      : offset_(p.get_double("offset")),
        repeat_(p.get_int("repeat")),
        enabled_(p.get_bool("enabled")),
        label_(p.get_string("label")) {
    for (double w : p.get_double_list("weights")) weight_sum_ += w;
    for (int64_t s : p.get_int_list("sizes")) size_sum_ += s;
    tag_count_ = p.get_string_list("tags").size();
    if (repeat_ < 0)
      throw efflow::UserError("repeat: must be >= 0, got " + std::to_string(repeat_));
  }
  double apply(double x) const override {
    return enabled_ ? x + offset_ * static_cast<double>(repeat_) : x;
  }
  std::string label() const override {
    return label_ + "/" + std::to_string(static_cast<int>(weight_sum_)) + "/" +
           std::to_string(size_sum_) + "/" + std::to_string(tag_count_);
  }

 private:
  double offset_;
  int64_t repeat_;
  bool enabled_;
  std::string label_;
  double weight_sum_ = 0;
  int64_t size_sum_ = 0;
  size_t tag_count_ = 0;
};

class Multiplier : public TestWidget {
 public:
  explicit Multiplier(const Params& p) : factor_(p.get_double("factor")) {}
  double apply(double x) const override { return x * factor_; }
  std::string label() const override { return "multiplier"; }

 private:
  double factor_;
};

std::vector<efflow::ParamSpec> adder_params() {
  return {
      {"offset", ParamType::kDouble, 1.0, "added to the input, repeat times"},
      {"repeat", ParamType::kInt, int64_t{1}, "how often offset is added"},
      {"enabled", ParamType::kBool, true, "false: the identity"},
      {"label", ParamType::kString, std::string("adder"), "a name to report"},
      {"weights", ParamType::kDoubleList, std::vector<double>{1.0, 2.0}, "summed into label"},
      {"sizes", ParamType::kIntList, std::vector<int64_t>{1, 2}, "summed into label"},
      {"tags", ParamType::kStringList, std::vector<std::string>{}, "counted into label"},
  };
}

}  // namespace

EFFLOW_PLUGIN_LIBRARY(
    "test_widgets", "1.2.3",
    efflow::plugin_entry<TestWidget>("adder", "adds offset * repeat", adder_params(),
                                     [](const Params& p) { return new Adder(p); }),
    efflow::plugin_entry<TestWidget>("multiplier", "multiplies by factor",
                                     {{"factor", ParamType::kDouble, 2.0, "the factor"}},
                                     [](const Params& p) { return new Multiplier(p); }))
