// Reports of a sweep: the paper's tables and figures from the runs' metrics.
//
// Runs are grouped into cells by their sweep labels without the seed (train.seed); each cell's
// figures are mean +- sample std over its finished seeds, and a cell with fewer finished seeds
// than jobs is marked incomplete, never averaged silently.
//   simulated tasks (metrics.jsonl): success per sampler/NFE, both the paper's max over the
//     in-training evaluations and the mean of the last 3; ms per decision; epochs until the
//     success first reaches 50% of the run's maximum; training and evaluation seconds.
//   toy tasks (eval.json): sliced Wasserstein per NFE and the velocity change.
// Written to OUT_DIR: report.md, results.csv (one row per run and sampler/NFE), tables.tex
// (method x task), and PNG figures (success vs NFE, learning curves with seed bands, success vs
// ms per decision; toy: SW vs NFE, velocity change).
#pragma once

#include <string>
#include <vector>

#include "efflow_export.h"

namespace efflow {

struct ReportSummary {
  std::string markdown;              // path of report.md
  std::vector<std::string> figures;  // paths of the PNGs
  int cells = 0, incomplete_cells = 0;
};

// UserError naming the path for a folder that is not a sweep directory.
EFFLOW_EXPORT ReportSummary write_sweep_report(const std::string& sweep_dir,
                                               const std::string& out_dir);

}  // namespace efflow
