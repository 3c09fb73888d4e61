// Which efflow this is: the release version and the git commit it was built from, for
// `efflow --version` and every run's record (run.json), so that a result says what made it.
#pragma once

#include <string>

#include "efflow_export.h"

namespace efflow {

EFFLOW_EXPORT std::string efflow_version();  // "0.1.0"
// "3570d86" (with "-dirty" when the tree had uncommitted changes at configure time); "unknown"
// outside a git checkout.
EFFLOW_EXPORT std::string efflow_git_commit();

}  // namespace efflow
