// Reports of a sweep, or of training runs, from the runs' metrics: the paper's tables and figures.
//
// Runs are grouped into cells by their sweep labels without the seed (train.seed); each cell's
// figures are mean +- sample std over its finished seeds, and a cell with fewer finished seeds
// than jobs is marked incomplete, never averaged silently. Runs that are not a sweep's (plain
// `efflow train` run directories) are grouped by their config.yaml without train.seed (and
// without the keys the caller ignores); a cell is named by the config keys in which the cells
// differ.
//   simulated tasks (metrics.jsonl): success per sampler/NFE, both the paper's max over the
//     in-training evaluations and the mean of the last 3; ms per decision; epochs until the
//     success first reaches 50% of the run's maximum; training and evaluation seconds.
//   toy tasks (eval.json): sliced Wasserstein per NFE and the velocity change.
// Written to OUT_DIR (each file atomically): report.md, report.html (the same as one page with
// the figures, relative links only), results.csv (one row per run and sampler/NFE), tables.tex
// (method x task), and PNG figures (success vs NFE, learning curves with seed bands, success vs
// ms per decision; toy: SW vs NFE, velocity change; every logged loss term over training).
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "efflow_export.h"

namespace efflow {

struct ReportOptions {
  // Time to policy: the first evaluation whose success is at least this.
  double threshold = 0.9;
  // Loss milestones: the first logged step at which term (a key of metrics.jsonl's loss lines:
  // "loss", "data", ...) fell below the level.
  std::vector<std::pair<std::string, double>> loss_below;
  // Plain runs: config keys (dotted, "train.steps") left out when grouping runs into cells,
  // besides train.seed.
  std::vector<std::string> ignore_keys;
};

struct ReportSummary {
  std::string markdown;              // path of report.md
  std::string html;                  // path of report.html (report.md as one page)
  std::vector<std::string> figures;  // paths of the PNGs
  int cells = 0, incomplete_cells = 0;
};

// UserError naming the path for a folder that is not a sweep directory.
EFFLOW_EXPORT ReportSummary write_sweep_report(const std::string& sweep_dir,
                                               const std::string& out_dir,
                                               const ReportOptions& options = {});

// Plain run directories of `efflow train` (each with config.yaml and metrics.jsonl; UserError
// naming the first that is not one). Every run given counts as finished.
EFFLOW_EXPORT ReportSummary write_runs_report(const std::vector<std::string>& run_dirs,
                                              const std::string& out_dir,
                                              const ReportOptions& options = {});

// Reads one run directory's metrics.jsonl (and eval.json, when there is one) as the reports do,
// and throws the UserError a report would (naming the file and line of what efflow did not
// write); the fuzz targets of the readers (tests/fuzz) call it.
EFFLOW_EXPORT void read_run_files(const std::string& run_dir);

}  // namespace efflow
