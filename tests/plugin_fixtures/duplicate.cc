// A second library that also defines test_widget/adder: loading it next to widgets.cc must be
// refused, naming both files.
#include "efflow/registry/plugin_abi.h"
#include "test_widget.h"

namespace {
struct Same : efflow::testing::TestWidget {
  double apply(double x) const override { return x; }
  std::string label() const override { return "same"; }
};
}  // namespace

EFFLOW_PLUGIN_LIBRARY("test_widgets_copy", "0.0.1",
                      efflow::plugin_entry<efflow::testing::TestWidget>("adder", "a second adder",
                                                                        {},
                                                                        [](const efflow::Params&) {
                                                                          return new Same();
                                                                        }))
