// The selfcheck summary: every report passes and the table names each one.
#include "efflow/equi/selfcheck.h"

#include <gtest/gtest.h>

#include <cstdio>

namespace efflow::equi {
namespace {

TEST(EquivarianceSelfcheck, AllPass) {
  const std::vector<EquivarianceReport> reports = equivariance_selfcheck();
  const std::string table = format_equivariance_reports(reports);
  std::printf("%s", table.c_str());
  ASSERT_GE(reports.size(), 7u);
  for (const EquivarianceReport& r : reports) {
    EXPECT_TRUE(r.passed) << r.name << ": " << r.max_relative_error << " > " << r.bound;
    EXPECT_NE(table.find(r.name), std::string::npos);
  }
}

}  // namespace
}  // namespace efflow::equi
