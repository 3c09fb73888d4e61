// The whole out-of-tree plugin: one component, its parameters and its registration.
#include <efflow/registry/plugin_abi.h>

#include "../test_widget.h"

namespace {

class Scaler : public efflow::testing::TestWidget {
 public:
  explicit Scaler(const efflow::Params& p) : scale_(p.get_double("scale")) {}
  double apply(double x) const override { return scale_ * x; }
  std::string label() const override { return "scaler"; }

 private:
  double scale_;
};

}  // namespace

EFFLOW_PLUGIN_LIBRARY("oot_widgets", "0.3.0",
                      efflow::plugin_entry<efflow::testing::TestWidget>(
                          "scaler", "multiplies by scale (built out of tree)",
                          {{"scale", efflow::ParamType::kDouble, 0.5, "the factor"}},
                          [](const efflow::Params& p) { return new Scaler(p); }))
