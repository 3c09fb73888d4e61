// `efflow report SWEEP_DIR [--out DIR]`: the sweep's tables (Markdown, CSV, LaTeX) and figures
// (PNG) from its runs' metrics; incomplete cells are marked, not averaged silently.
#include "efflow/train/report.h"

#include <cstdio>
#include <filesystem>

#include "command.h"

namespace efflow::app {
namespace {

struct ReportArgs {
  std::string dir;
  std::string out;
};

void run_report(const ReportArgs& args) {
  const std::string out =
      args.out.empty() ? (std::filesystem::path(args.dir) / "report").string() : args.out;
  const ReportSummary s = write_sweep_report(args.dir, out);
  std::printf("%s (%d cells, %d incomplete; %zu figures in %s)\n", s.markdown.c_str(), s.cells,
              s.incomplete_cells, s.figures.size(), out.c_str());
}

void setup_report(CLI::App& parent) {
  auto args = std::make_shared<ReportArgs>();
  CLI::App* cmd = parent.add_subcommand("report", "Tables and figures of a sweep directory");
  cmd->add_option("dir", args->dir, "Sweep directory")->required();
  cmd->add_option("--out", args->out, "Report folder (default SWEEP_DIR/report)");
  cmd->callback([args] { run_report(*args); });
}

}  // namespace
EFFLOW_COMMAND(setup_report);
}  // namespace efflow::app
