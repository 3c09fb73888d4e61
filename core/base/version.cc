#include "efflow/base/version.h"

#ifndef EFFLOW_VERSION_STRING
#define EFFLOW_VERSION_STRING "unknown"
#endif
#ifndef EFFLOW_GIT_COMMIT
#define EFFLOW_GIT_COMMIT "unknown"
#endif

namespace efflow {

std::string efflow_version() { return EFFLOW_VERSION_STRING; }
std::string efflow_git_commit() { return EFFLOW_GIT_COMMIT; }

}  // namespace efflow
