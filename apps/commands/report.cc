// `efflow report SWEEP_DIR [--out DIR]` or `efflow report RUN_DIR... --out DIR`: the tables
// (Markdown, CSV, LaTeX) and figures (PNG; loss curves of every logged term included) of a
// sweep, or of training runs grouped by their configs, from the runs' metrics, and report.html,
// all of it as one page; incomplete cells are marked, not averaged silently.
//   --threshold X        time to success >= X (default 0.9)
//   --loss-below T=X     also the first step each loss term T fell below X (repeatable)
//   --ignore KEY         run directories: a config key left out when grouping (repeatable)
#include "efflow/lab/report.h"

#include <cstdio>
#include <filesystem>

#include "command.h"
#include "efflow/lab/sweep.h"

namespace efflow::app {
namespace {

struct ReportArgs {
  std::vector<std::string> dirs;
  std::string out;
  ReportOptions options;
  std::vector<std::string> loss_below;
};

// "data=0.15" -> ("data", 0.15); UserError naming the option otherwise.
std::pair<std::string, double> parse_loss_level(const std::string& text) {
  const size_t eq = text.find('=');
  const std::string term = eq == std::string::npos ? "" : text.substr(0, eq);
  const std::string level = eq == std::string::npos ? "" : text.substr(eq + 1);
  try {
    size_t used = 0;
    const double value = std::stod(level, &used);
    if (!term.empty() && used == level.size()) return {term, value};
  } catch (const std::exception&) {
  }
  throw UserError("--loss-below '" + text + "': expected TERM=LEVEL, e.g. data=0.15");
}

void run_report(ReportArgs& args) {
  for (const std::string& text : args.loss_below) {
    args.options.loss_below.push_back(parse_loss_level(text));
  }
  const bool sweep = args.dirs.size() == 1 && is_sweep_dir(args.dirs.front());
  ReportSummary s;
  if (sweep) {
    const std::string out = args.out.empty()
                                ? (std::filesystem::path(args.dirs.front()) / "report").string()
                                : args.out;
    s = write_sweep_report(args.dirs.front(), out, args.options);
  } else {
    if (args.out.empty()) {
      throw UserError(
          "--out: required when the directories are training runs, not one sweep "
          "directory (the report folder to write)");
    }
    s = write_runs_report(args.dirs, args.out, args.options);
  }
  std::printf("%s (%d cells, %d incomplete; %zu figures in %s; one page: %s)\n", s.markdown.c_str(),
              s.cells, s.incomplete_cells, s.figures.size(),
              std::filesystem::path(s.markdown).parent_path().c_str(), s.html.c_str());
}

void setup_report(CLI::App& parent) {
  auto args = std::make_shared<ReportArgs>();
  CLI::App* cmd = parent.add_subcommand(
      "report", "Tables and figures (report.md, report.html) of a sweep directory or of runs");
  cmd->add_option("dirs", args->dirs, "A sweep directory, or training run directories")->required();
  cmd->add_option("--out", args->out,
                  "Report folder (default SWEEP_DIR/report; required for run directories)");
  cmd->add_option("--threshold", args->options.threshold,
                  "Time to policy: first evaluation with success >= this (default 0.9)")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--loss-below", args->loss_below,
                  "TERM=LEVEL: first logged step the loss term fell below LEVEL (repeatable)")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  cmd->add_option("--ignore", args->options.ignore_keys,
                  "Run directories: config key left out when grouping runs (repeatable)")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  cmd->callback([args] { run_report(*args); });
}

}  // namespace
EFFLOW_COMMAND(setup_report);
}  // namespace efflow::app
