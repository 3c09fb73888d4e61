// Result files that readers (efflow eval, sweep status, reports, other processes) may open at
// any moment are written whole or not at all.
#pragma once

#include <string>

#include "efflow_export.h"

namespace efflow {

// Writes `text` to a hidden temporary file beside `path` and renames it over `path`, so that a
// reader sees the old file or the new one, never half of one. UserError naming `path` when the
// folder cannot be written.
EFFLOW_EXPORT void write_file_atomically(const std::string& path, const std::string& text);

}  // namespace efflow
