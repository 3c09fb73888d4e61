// A tiny plugin kind for testing the registry and configs without the real interfaces:
// a "test_widget" maps a number to a number. Fixture libraries in this folder implement it.
#pragma once

#include <string>

namespace efflow::testing {

struct TestWidget {
  static constexpr const char* kKind = "test_widget";
  virtual ~TestWidget() = default;
  virtual double apply(double x) const = 0;
  virtual std::string label() const = 0;
};

}  // namespace efflow::testing
