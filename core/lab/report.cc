#include "efflow/lab/report.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "efflow/base/atomic_file.h"
#include "efflow/base/error.h"
#include "efflow/config/config.h"
#include "efflow/lab/plot.h"
#include "efflow/lab/sweep.h"
#include "efflow/train/experiment.h"

namespace efflow {
namespace {

namespace fs = std::filesystem;

constexpr const char* kSeedKey = "train.seed";

struct EvalPoint {
  int64_t step = 0;
  double epoch = 0, success = 0, ms = 0;
  // Wall minutes from the empty run directory to the end of this evaluation (the training
  // processes' clocks added up over resumed segments); NaN when no loss line was logged at
  // the evaluation's step.
  double minutes = std::nan("");
};

// One measurement of the one-step diagnostics (train.diagnose_every; train/diagnostics.h).
struct DiagnosticsPoint {
  int64_t step = 0;
  std::vector<std::pair<double, std::pair<double, double>>> per_t;  // t -> (bias, variance)
  // NFE -> (error, spread, gripper error; NaN without a gripper)
  std::map<int, std::array<double, 3>> per_nfe;
};

// One finished run, as its files tell it.
struct RunData {
  std::string name;  // the sweep job's folder name, or the run directory
  std::string seed;
  int64_t planned_steps = 0;  // plain runs: train.steps of the config (0: not known)
  bool toy = false;
  // Simulated: evaluations per label ("nfe1", "ddim_nfe10"), in step order.
  std::map<std::string, std::vector<EvalPoint>> evals;
  std::vector<std::string> labels;  // the policy's own sampler first, each by NFE
  double train_s = 0, eval_s = 0;
  // Threads of its training processes, the most any session used (run.json; 0: no record).
  int threads = 0;
  // The builds (run.json's git_commit) of its training sessions; empty without a record.
  std::set<std::string> builds;
  int64_t steps = 0;
  // Loss lines: each logged term ("loss", "data", ...) as (step, value), in step order.
  std::map<std::string, std::vector<std::pair<int64_t, double>>> terms;
  // Velocity change along the sampling path: toy eval.json; for a simulated run the last
  // evaluation that measured it, else the eval.json of an `efflow eval` of the run (runs
  // trained before training measured it); NaN: not measured.
  double velocity_change = std::nan("");
  std::vector<DiagnosticsPoint> diagnostics;  // in step order
  // Toy.
  std::vector<int> nfe;
  std::vector<double> sw;
};

// Cells: the runs of one setting over its seeds.
struct Cell {
  // "policy=noacc, task=lift_d1" (labels_text), or a plain run's experiment name when that
  // alone tells the cells apart: tables, CSV and legends.
  std::string name;
  std::vector<std::pair<std::string, std::string>> labels;
  int jobs = 0;
  std::vector<RunData> runs;  // finished ones
  // When `name` is shorter than its labels (a plain run's experiment name): every label.
  std::string details;
  bool complete() const { return static_cast<int>(runs.size()) == jobs; }
};

struct Stat {
  double mean = 0, std = std::nan("");
  int n = 0;
};

Stat stat_of(const std::vector<double>& v) {
  Stat s;
  s.n = static_cast<int>(v.size());
  if (v.empty()) return {std::nan(""), std::nan(""), 0};
  for (double x : v) s.mean += x;
  s.mean /= s.n;
  if (s.n > 1) {
    double ss = 0;
    for (double x : v) ss += (x - s.mean) * (x - s.mean);
    s.std = std::sqrt(ss / (s.n - 1));
  }
  return s;
}

std::string fmt(double v, const char* format = "%.2f") {
  if (std::isnan(v)) return "n/a";
  char b[32];
  std::snprintf(b, sizeof b, format, v);
  return b;
}

std::string fmt(const Stat& s, const char* format = "%.2f") {
  if (s.n == 0) return "n/a";
  return s.n > 1 ? fmt(s.mean, format) + " ± " + fmt(s.std, format) : fmt(s.mean, format);
}

std::string now_text() {
  char when[32];
  const std::time_t now = std::time(nullptr);
  std::strftime(when, sizeof when, "%Y-%m-%d %H:%M UTC", std::gmtime(&now));
  return when;
}

// The options as `efflow report` flags, for the command line a report names.
std::string options_text(const ReportOptions& options) {
  std::string text;
  if (options.threshold != ReportOptions{}.threshold)
    text += " --threshold " + fmt(options.threshold, "%g");
  for (const auto& [term, level] : options.loss_below)
    text += " --loss-below " + term + "=" + fmt(level, "%g");
  for (const std::string& key : options.ignore_keys) text += " --ignore " + key;
  return text;
}

// "nfe5" or "ddim_nfe10": "nfe" then digits, after an optional SAMPLER_ prefix.
bool valid_label(const std::string& label) {
  const size_t at = label.rfind("nfe");
  if (at == std::string::npos || (at != 0 && (at < 2 || label[at - 1] != '_'))) return false;
  const std::string digits = label.substr(at + 3);
  return !digits.empty() && digits.size() <= 6 &&
         digits.find_first_not_of("0123456789") == std::string::npos;
}

// "nfe5" -> 5, "ddim_nfe10" -> 10.
int label_nfe(const std::string& label) { return std::stoi(label.substr(label.rfind("nfe") + 3)); }
// "nfe5" -> "", "ddim_nfe10" -> "ddim".
std::string label_sampler(const std::string& label) {
  const size_t at = label.rfind("_nfe");
  return at == std::string::npos ? "" : label.substr(0, at);
}
std::string label_text(const std::string& label) {
  const std::string sampler = label_sampler(label);
  return (sampler.empty() ? "" : sampler + " ") + "NFE " + std::to_string(label_nfe(label));
}

// Keys of a metrics line that are bookkeeping, not loss terms. Every other number of a line
// that is not an evaluation's or a diagnostics' is a term ("loss", "data", a validation loss
// "val_loss" on a line of its own), so that a term the trainer starts to log is plotted
// without code here.
bool is_loss_term(const std::string& key) {
  for (const char* other :
       {"step", "epoch", "lr", "it_per_s", "elapsed_s", "eval_s", "velocity_change"}) {
    if (key == other) return false;
  }
  return true;
}

// What a run's run.json says of the processes that trained it (the first session and each
// resume): the most threads any of them used, and their builds (git_commit). Nothing when there
// is no readable record (runs from before run.json, copied runs).
struct SessionRecord {
  int threads = 0;
  std::set<std::string> builds;
};

SessionRecord read_session_record(const fs::path& run_json) {
  SessionRecord out;
  std::ifstream in(run_json);
  if (!in) return out;
  const nlohmann::json record = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (!record.is_object()) return out;
  auto take = [&](const nlohmann::json& session) {
    const auto it = session.find("threads");
    if (it != session.end() && it->is_number_integer() && it->get<int64_t>() > 0 &&
        it->get<int64_t>() < 100000) {
      out.threads = std::max(out.threads, static_cast<int>(it->get<int64_t>()));
    }
    const auto commit = session.find("git_commit");
    if (commit != session.end() && commit->is_string() && !commit->get<std::string>().empty())
      out.builds.insert(commit->get<std::string>());
  };
  take(record);
  const auto resumes = record.find("resumes");
  if (resumes != record.end() && resumes->is_array()) {
    for (const nlohmann::json& session : *resumes) {
      if (session.is_object()) take(session);
    }
  }
  return out;
}

RunData read_run(const std::string& run_dir) {
  RunData r;
  r.name = run_dir;
  const fs::path eval_json = fs::path(run_dir) / "eval.json";
  const fs::path metrics_path = fs::path(run_dir) / "metrics.jsonl";
  std::ifstream metrics(metrics_path);
  // elapsed_s restarts in a resumed process: add up the segments. An evaluation at step s runs
  // after the log line of step s, so it is inside the elapsed_s of later lines only. `offset`
  // is the clock of the segments before this one (the time from a segment's last line to its
  // end, when it was killed, is lost).
  double previous = 0, included = 0, pending = 0, offset = 0;
  int64_t last_logged_step = -1;
  int line_number = 0;
  for (std::string line; std::getline(metrics, line);) {
    ++line_number;
    if (line.empty()) continue;
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(line);
    } catch (const nlohmann::json::exception& e) {
      // Every error of the parser, not only parse_error: a number beyond double (1e400) is an
      // out_of_range, which escaped as an internal error (found by fuzz_metrics).
      // A running trainer's line being written has no newline yet: leave it for the next report.
      if (metrics.eof()) break;
      throw UserError(metrics_path.string() + ":" + std::to_string(line_number) +
                      ": not a JSON line (" + e.what() + ")");
    }
    // A metrics line efflow did not write (edited, truncated by hand, from another tool) is one
    // message naming the file and line, never an internal error or a wrapped number.
    auto where = [&] { return metrics_path.string() + ":" + std::to_string(line_number); };
    auto step_of = [&](const nlohmann::json& line_json) {
      const auto it = line_json.find("step");
      if (it == line_json.end() || !it->is_number_integer() || it->get<int64_t>() < 0 ||
          it->get<int64_t>() > (int64_t{1} << 50)) {
        throw UserError(where() + ": expected a step (a non-negative integer)");
      }
      return it->get<int64_t>();
    };
    try {
      if (!j.is_object()) throw UserError(where() + ": expected a JSON object");
      if (j.contains("eval")) {
        const double seconds = j.value("eval_s", 0.0);
        pending += seconds;
        r.eval_s += seconds;
        const bool timed = step_of(j) == last_logged_step;
        for (const auto& [key, value] : j["eval"].items()) {
          if (key.rfind("success_", 0) != 0) continue;
          const std::string label = key.substr(8);
          if (!value.is_number() || !valid_label(label)) {
            throw UserError(where() + ": " + key +
                            ": expected the success rate of a label nfeN or SAMPLER_nfeN");
          }
          EvalPoint p;
          p.step = step_of(j);
          // Runs from before metrics carried epochs have none: their epochs read n/a.
          p.epoch = j.value("epoch", std::nan(""));
          p.success = value.get<double>();
          p.ms = j["eval"].value("decision_ms_" + label, 0.0);
          if (timed) p.minutes = (offset + previous + seconds) / 60.0;
          r.evals[label].push_back(p);
        }
        if (j.contains("velocity_change")) r.velocity_change = j["velocity_change"].get<double>();
      } else if (j.contains("diagnostics")) {
        DiagnosticsPoint d;
        d.step = step_of(j);
        // at(), never a const operator[]: on a missing key that reads past the map (the
        // fuzzer's heap-use-after-free), where at() throws, as for any line efflow did not
        // write. A time or NFE must be a whole, finite number: NaN keys would break the sort.
        const nlohmann::json& m = j["diagnostics"];
        auto number = [&](const std::string& text, const char* what) {
          size_t used = 0;
          const double v = std::stod(text, &used);
          if (used != text.size() || !std::isfinite(v)) {
            throw UserError(where() + ": diagnostics: " + what + " '" + text +
                            "' is not a finite number");
          }
          return v;
        };
        if (m.contains("t")) {
          for (const auto& [t, e] : m.at("t").items()) {
            d.per_t.push_back(
                {number(t, "t"), {e.at("bias").get<double>(), e.at("variance").get<double>()}});
          }
          std::sort(d.per_t.begin(), d.per_t.end());
        }
        for (const auto& [nfe, e] : m.at("nfe").items()) {
          const double n = number(nfe, "nfe");
          if (n < 1 || n > 1e6 || n != std::floor(n)) {
            throw UserError(where() + ": diagnostics: nfe '" + nfe + "' is not an NFE");
          }
          d.per_nfe[static_cast<int>(n)] = {e.at("error").get<double>(),
                                            e.at("spread").get<double>(),
                                            e.value("gripper_error", std::nan(""))};
        }
        r.diagnostics.push_back(std::move(d));
      } else if (j.contains("loss")) {
        if (!j["loss"].is_number()) throw UserError(where() + ": loss: expected a number");
        const double elapsed = j.value("elapsed_s", 0.0);
        if (elapsed < previous) {
          r.train_s += previous - included;
          offset += previous;
          previous = included = pending = 0;
        }
        included += pending;
        pending = 0;
        previous = elapsed;
        r.steps = last_logged_step = step_of(j);
      }
      if (!j.contains("diagnostics")) {
        int64_t step = -1;
        for (const auto& [key, value] : j.items()) {
          if (!value.is_number() || !is_loss_term(key)) continue;
          if (step < 0) step = step_of(j);
          r.terms[key].emplace_back(step, value.get<double>());
        }
      }
    } catch (const nlohmann::json::exception& e) {
      throw UserError(where() + ": not a metrics line efflow writes (" + e.what() + ")");
    } catch (const std::logic_error& e) {  // stoi / stod of a label or a time
      throw UserError(where() + ": not a metrics line efflow writes (" + e.what() + ")");
    }
  }
  r.train_s += previous - included;
  SessionRecord sessions = read_session_record(fs::path(run_dir) / "run.json");
  r.threads = sessions.threads;
  r.builds = std::move(sessions.builds);
  for (const auto& [label, points] : r.evals) r.labels.push_back(label);
  std::sort(r.labels.begin(), r.labels.end(), [](const std::string& a, const std::string& b) {
    return std::make_pair(!label_sampler(a).empty(), label_nfe(a)) <
           std::make_pair(!label_sampler(b).empty(), label_nfe(b));
  });
  if (fs::exists(eval_json)) {
    if (!fs::is_regular_file(eval_json)) throw UserError(eval_json.string() + ": not a file");
    std::ifstream f(eval_json);
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(f);
    } catch (const nlohmann::json::exception& e) {
      throw UserError(eval_json.string() + ": not an eval.json efflow writes (" + e.what() + ")");
    }
    if (!j.is_object()) throw UserError(eval_json.string() + ": expected a JSON object");
    if (j.contains("sliced_wasserstein")) {
      r.toy = true;
      try {
        r.nfe = j.at("nfe").get<std::vector<int>>();
        r.sw = j["sliced_wasserstein"].get<std::vector<double>>();
      } catch (const nlohmann::json::exception& e) {
        throw UserError(eval_json.string() + ": not an eval.json efflow writes (" + e.what() + ")");
      }
      if (r.nfe.size() != r.sw.size()) {
        throw UserError(eval_json.string() + ": nfe and sliced_wasserstein differ in length");
      }
    }
    const bool measured_in_training = !r.toy && std::isfinite(r.velocity_change);
    if (!measured_in_training && j.contains("velocity_change") && j["velocity_change"].is_number())
      r.velocity_change = j["velocity_change"].get<double>();
  }
  return r;
}

// Per run and label: max over evaluations, mean of the last 3, median ms, epochs to 50% of
// the run's maximum (nan when the maximum is 0).
struct RunScores {
  double max = 0, last3 = 0, ms = 0, epochs_to_half = std::nan("");
};

RunScores scores(const std::vector<EvalPoint>& points) {
  RunScores s;
  if (points.empty()) return {std::nan(""), std::nan(""), std::nan(""), std::nan("")};
  std::vector<double> ms;
  for (const EvalPoint& p : points) {
    s.max = std::max(s.max, p.success);
    ms.push_back(p.ms);
  }
  const size_t from = points.size() > 3 ? points.size() - 3 : 0;
  for (size_t i = from; i < points.size(); ++i) s.last3 += points[i].success;
  s.last3 /= static_cast<double>(points.size() - from);
  std::sort(ms.begin(), ms.end());
  s.ms = ms[ms.size() / 2];
  if (s.max > 0 && !std::isnan(points.front().epoch)) {
    for (const EvalPoint& p : points) {
      if (p.success >= 0.5 * s.max) {
        s.epochs_to_half = p.epoch;
        break;
      }
    }
  }
  return s;
}

// The first evaluation at or above `threshold`; nullptr when none reached it.
const EvalPoint* first_at(const std::vector<EvalPoint>& points, double threshold) {
  for (const EvalPoint& p : points) {
    if (p.success >= threshold) return &p;
  }
  return nullptr;
}

// The first logged step at which `term` was below `level`; NaN when it never was.
double first_below(const RunData& r, const std::string& term, double level) {
  const auto it = r.terms.find(term);
  if (it == r.terms.end()) return std::nan("");
  for (const auto& [step, value] : it->second) {
    if (value < level) return static_cast<double>(step);
  }
  return std::nan("");
}

std::string cell_value(const Cell& c, const std::string& key) {
  for (const auto& [k, v] : c.labels) {
    if (k == key) return v;
  }
  return "";
}

// The name of a config key in cell names and legends: its last part, or the block's name for a
// plugin type ("train.batch_size" -> "batch_size", "policy.objective.type" -> "objective"), so
// that a name stays short and still says which key it is.
std::string short_config_key(std::string key) {
  if (key.size() > 5 && key.compare(key.size() - 5, 5, ".type") == 0) key.resize(key.size() - 5);
  const size_t dot = key.rfind('.');
  return dot == std::string::npos ? key : key.substr(dot + 1);
}

// "batch_size=64, objective=fabo": each label as short key = value, the full key where two
// keys would get one short key (eval.nfe, policy.sampler.nfe); `skip` is left out.
std::string labels_text(const std::vector<std::pair<std::string, std::string>>& labels,
                        const std::string& skip = "") {
  std::map<std::string, int> uses;
  for (const auto& [k, v] : labels) ++uses[short_config_key(k)];
  std::string text;
  for (const auto& [k, v] : labels) {
    if (k == skip) continue;
    const std::string key = uses[short_config_key(k)] > 1 ? k : short_config_key(k);
    text += (text.empty() ? "" : ", ") + key + "=" + v;
  }
  return text;
}

// The cell of `labels`, added (named by them; "all" without labels) when it is not there yet.
Cell& cell_for(std::vector<Cell>& cells,
               const std::vector<std::pair<std::string, std::string>>& labels) {
  for (Cell& c : cells) {
    if (c.labels == labels) return c;
  }
  Cell c;
  c.labels = labels;
  c.name = labels_text(labels);
  if (c.name.empty()) c.name = "all";
  cells.push_back(std::move(c));
  return cells.back();
}

std::vector<Cell> collect_cells(const std::string& dir, const SweepSpec& spec) {
  std::vector<Cell> cells;
  for (const SweepJob& job : spec.jobs) {
    std::vector<std::pair<std::string, std::string>> labels;
    std::string seed;
    for (const auto& [k, v] : job.labels) {
      if (k == kSeedKey) {
        seed = v;
      } else {
        labels.emplace_back(k, v);
      }
    }
    Cell& cell = cell_for(cells, labels);
    ++cell.jobs;
    if (job_state(dir, job) == JobState::kDone) {
      // The marker outlives a run folder deleted by hand: without this, the job would count as
      // done with no evaluations at all.
      if (!fs::is_directory(job_run_dir(dir, job))) {
        throw UserError("'" + job_run_dir(dir, job) + "': the run of job " + job.name +
                        " is missing, though jobs/" + job.name +
                        ".done says it finished (remove that file and run the sweep again to "
                        "train it again)");
      }
      RunData run = read_run(job_run_dir(dir, job));
      run.name = job.name;
      run.seed = seed;
      cell.runs.push_back(std::move(run));
    }
  }
  return cells;
}

std::string seeds_text(const Cell& c) {
  return std::to_string(c.runs.size()) + "/" + std::to_string(c.jobs) +
         (c.complete() ? "" : " (incomplete)");
}

// The labels every run of the cell has, in the runs' order.
std::vector<std::string> cell_labels(const Cell& c) {
  if (c.runs.empty()) return {};
  std::vector<std::string> labels = c.runs.front().labels;
  for (const RunData& r : c.runs) {
    labels.erase(std::remove_if(labels.begin(), labels.end(),
                                [&](const std::string& l) { return !r.evals.count(l); }),
                 labels.end());
  }
  return labels;
}

struct CellLabelStats {
  Stat max, last3, ms, epochs;
};

// The builds that trained the runs of `cells` (run.json's git_commit). In-training timings
// are comparable only within one build: a faster engine moves every ms it measures.
std::set<std::string> builds_of(std::initializer_list<const Cell*> cells) {
  std::set<std::string> out;
  for (const Cell* c : cells) {
    for (const RunData& r : c->runs) out.insert(r.builds.begin(), r.builds.end());
  }
  return out;
}

// The mark of ms figures that mix builds, and the note that explains it under a table.
constexpr const char* kMixedBuildsMark = " †";
void write_mixed_builds_note(std::ostream& md, const std::set<std::string>& builds) {
  md << "\n† from runs of more than one build (run.json's git_commit; here ";
  for (auto it = builds.begin(); it != builds.end(); ++it)
    md << (it == builds.begin() ? "" : ", ") << *it;
  md << "): in-training timings of different builds do not compare. Time the policies side by "
        "side on one build (`policy_bench RUN --cost --nfe N`).\n";
}

CellLabelStats cell_stats(const Cell& c, const std::string& label) {
  std::vector<double> max, last3, ms, epochs;
  for (const RunData& r : c.runs) {
    const RunScores s = scores(r.evals.at(label));
    max.push_back(s.max);
    last3.push_back(s.last3);
    ms.push_back(s.ms);
    if (!std::isnan(s.epochs_to_half)) epochs.push_back(s.epochs_to_half);
  }
  return {stat_of(max), stat_of(last3), stat_of(ms), stat_of(epochs)};
}

std::string slug(const std::string& text) {
  std::string s;
  for (char c : text) s += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
  return s;
}

// A cell in the legend of a figure of one task: its name without the task, which the title says.
std::string legend_name(const Cell& c, const std::string& task) {
  if (task.empty()) return c.name;
  const std::string text = labels_text(c.labels, "task");
  return text.empty() ? "all runs" : text;
}

// The standard deviation as a band's half width (0 for a single seed).
double spread(const Stat& s) { return std::isnan(s.std) ? 0 : s.std; }

// Simulated: evaluated in training. A toy run without eval.json (plain `efflow train`, no
// `efflow eval` yet) is neither: it has only loss curves, never empty success figures.
bool has_sim_runs(const Cell& c) {
  return std::any_of(c.runs.begin(), c.runs.end(),
                     [](const RunData& r) { return !r.toy && !r.evals.empty(); });
}
bool has_toy_runs(const Cell& c) { return !c.runs.empty() && c.runs.front().toy; }

// The y label of the velocity-change bars, in words and plain text (PLplot draws TeX as is).
constexpr const char* kVelocityChangeLabel = "mean |v(i+1) - v(i)| per step";

// The files of one report while they are written.
struct ReportWriter {
  std::string dir, out_dir;
  std::ostringstream md, tex, csv;
  ReportSummary summary;

  // What was run ("sweep ablation_v2", "3 runs of toy_cfm, toy_fabo"): every figure's title
  // ends with it, so that a figure taken out of the report still says what it shows.
  std::string subject;
  std::string title(const std::string& what) const {
    return subject.empty() ? what : what + " - " + subject;
  }

  void figure(const Figure& f, const std::string& file, const std::string& title) {
    const std::string path = (fs::path(out_dir) / (file + ".png")).string();
    f.write(path);
    summary.figures.push_back(path);
    md << "\n![" << title << "](" << file << ".png)\n";
  }
};

void write_header(ReportWriter& w, const SweepSpec& spec, const std::vector<Cell>& cells,
                  const ReportOptions& options) {
  int counts[5] = {0, 0, 0, 0, 0};
  for (const SweepJob& job : spec.jobs) ++counts[static_cast<int>(job_state(w.dir, job))];
  w.md << "# Sweep report: " << spec.name << "\n\n"
       << "Sweep directory `" << w.dir << "` (`efflow report " << w.dir << options_text(options)
       << "`, " << now_text() << "). " << spec.jobs.size() << " jobs: " << counts[2] << " done, "
       << counts[3] << " failed, " << counts[1] << " running, " << counts[4] << " stopped, "
       << counts[0] << " pending. Each cell is mean ± sample std "
       << "over its finished seeds (`" << kSeedKey << "`); seeds = finished/jobs.\n";
  for (const Cell& c : cells) {
    if (!c.complete()) ++w.summary.incomplete_cells;
  }
  if (w.summary.incomplete_cells == 0) return;
  w.md << "\n**Incomplete:** " << w.summary.incomplete_cells
       << " cells have unfinished or failed jobs; their figures cover only the finished seeds:\n";
  for (const Cell& c : cells) {
    if (!c.complete()) w.md << "- " << c.name << ": " << seeds_text(c) << "\n";
  }
  for (const SweepJob& job : spec.jobs) {
    if (job_state(w.dir, job) == JobState::kFailed) {
      w.md << "- failed " << job.name << ": " << job_last_log_line(w.dir, job) << "\n";
    }
  }
}

// The cost of the whole sweep: the finished runs' process clocks added up, and in CPU-hours at
// the threads each run recorded.
void write_total_time(ReportWriter& w, const std::vector<Cell>& cells) {
  double train_s = 0, eval_s = 0, cpu_s = 0;
  int runs = 0, unrecorded = 0;
  for (const Cell& c : cells) {
    for (const RunData& r : c.runs) {
      if (r.toy) continue;
      ++runs;
      train_s += r.train_s;
      eval_s += r.eval_s;
      if (r.threads == 0) ++unrecorded;
      cpu_s += (r.train_s + r.eval_s) * std::max(r.threads, 1);
    }
  }
  if (runs == 0) return;
  w.md << "\nTotal over the " << runs
       << " finished runs: " << fmt((train_s + eval_s) / 3600, "%.2f")
       << " h of process wall time (training " << fmt(train_s / 3600, "%.2f") << " h, evaluation "
       << fmt(eval_s / 3600, "%.2f") << " h); " << fmt(cpu_s / 3600, "%.2f")
       << " CPU-hours at the threads each run recorded in its run.json";
  if (unrecorded > 0) w.md << " (" << unrecorded << " without one counted at 1 thread)";
  w.md << ". A killed segment's time past its last checkpoint is not counted.\n";
}

void write_sim_tables(ReportWriter& w, const std::vector<Cell>& cells) {
  w.md << "\n## Success in simulation\n\n"
       << "max = the paper's number (best in-training evaluation); last 3 = mean of the last "
          "three evaluations; ms = median milliseconds of one policy decision (all candidates); "
          "epochs = training epochs until the success first reached half of the run's "
          "maximum.\n\n"
       << "| cell | sampler, NFE | success (max) | success (last 3) | ms per decision | epochs "
          "to 50% of max | seeds |\n|---|---|---|---|---|---|---|\n";
  std::set<std::string> mixed;  // the builds of cells whose runs mix them
  for (const Cell& c : cells) {
    const std::set<std::string> builds = builds_of({&c});
    if (builds.size() > 1) mixed.insert(builds.begin(), builds.end());
    for (const std::string& label : cell_labels(c)) {
      const CellLabelStats s = cell_stats(c, label);
      w.md << "| " << c.name << " | " << label_text(label) << " | " << fmt(s.max) << " | "
           << fmt(s.last3) << " | " << fmt(s.ms, "%.1f")
           << (builds.size() > 1 ? kMixedBuildsMark : "") << " | " << fmt(s.epochs, "%.1f") << " | "
           << seeds_text(c) << " |\n";
    }
  }
  if (!mixed.empty()) write_mixed_builds_note(w.md, mixed);
  w.md << "\n| cell | training s | steps/s | evaluation s | seeds |\n|---|---|---|---|---|\n";
  for (const Cell& c : cells) {
    if (c.runs.empty() || c.runs.front().toy) continue;
    std::vector<double> train, rate, evals;
    for (const RunData& r : c.runs) {
      train.push_back(r.train_s);
      rate.push_back(r.train_s > 0 ? static_cast<double>(r.steps) / r.train_s : 0);
      evals.push_back(r.eval_s);
    }
    w.md << "| " << c.name << " | " << fmt(stat_of(train), "%.0f") << " | "
         << fmt(stat_of(rate), "%.2f") << " | " << fmt(stat_of(evals), "%.0f") << " | "
         << seeds_text(c) << " |\n";
  }
  write_total_time(w, cells);
}

// The paper's table: method x task at each method's first NFE (its own sampler), as max over
// evaluations (also as LaTeX) and as mean of the last 3.
void write_method_task_tables(ReportWriter& w, const std::vector<Cell>& cells,
                              const std::vector<std::string>& tasks,
                              const std::vector<std::string>& methods) {
  for (const bool paper : {true, false}) {
    w.md << "\n### Method x task, success "
         << (paper ? "max over evaluations (the paper's)" : "mean of the last 3 evaluations")
         << ", each method at its first NFE\n\n| method |";
    for (const std::string& t : tasks) w.md << " " << t << " |";
    w.md << " mean |\n|---|";
    for (size_t i = 0; i <= tasks.size(); ++i) w.md << "---|";
    w.md << "\n";
    if (paper) {
      w.tex << "% efflow report " << w.dir << ": success (max over evaluations), mean ± std over "
            << "seeds\n\\begin{tabular}{l" << std::string(tasks.size() + 1, 'c') << "}\n"
            << "\\hline\nMethod";
      for (const std::string& t : tasks) w.tex << " & " << t;
      w.tex << " & Mean \\\\\n\\hline\n";
    }
    for (const std::string& m : methods) {
      w.md << "| " << m;
      if (paper) w.tex << m;
      std::vector<double> means;
      for (const std::string& t : tasks) {
        auto it = std::find_if(cells.begin(), cells.end(), [&](const Cell& c) {
          return cell_value(c, "task") == t && cell_value(c, "policy") == m;
        });
        std::string text = "–";
        const std::vector<std::string> labels =
            it == cells.end() ? std::vector<std::string>{} : cell_labels(*it);
        if (!labels.empty()) {
          const CellLabelStats stats = cell_stats(*it, labels.front());
          const Stat& s = paper ? stats.max : stats.last3;
          text = fmt(s) + (it->complete() ? "" : " *");
          means.push_back(s.mean);
        }
        w.md << " | " << text;
        if (paper) w.tex << " & " << text;
      }
      const std::string mean = means.size() == tasks.size() ? fmt(stat_of(means).mean) : "–";
      w.md << " | " << mean << " |\n";
      if (paper) w.tex << " & " << mean << " \\\\\n";
    }
    if (paper) w.tex << "\\hline\n\\end{tabular}\n";
  }
  w.md << "\n(* incomplete cell.)\n";
}

// The paper's speed claim (1-NFE EfficientFlow 56.1x faster than 100-step EquiDiff at similar
// success), per task: every method evaluated at Euler NFE 1 against every method evaluated
// with the full DDPM chain (NFE 100), as the ratio of their median ms per decision, with both
// success rates. "matched" holds when the 1-NFE success (max over evaluations, mean over
// seeds) is at least the DDPM one minus kMatchedMargin.
constexpr double kMatchedMargin = 0.1;

void write_speedup_section(ReportWriter& w, const std::vector<Cell>& cells,
                           const std::vector<std::string>& tasks) {
  const std::string one = "nfe1", chain = "nfe100";
  auto with_label = [&](const std::string& task, const std::string& label) {
    std::vector<const Cell*> out;
    for (const Cell& c : cells) {
      const std::vector<std::string> labels = cell_labels(c);
      if (cell_value(c, "task") == task &&
          std::find(labels.begin(), labels.end(), label) != labels.end())
        out.push_back(&c);
    }
    return out;
  };
  std::ostringstream rows;
  std::set<std::string> mixed;  // the builds of compared pairs that mix them
  for (const std::string& task : tasks) {
    for (const Cell* fast : with_label(task, one)) {
      const CellLabelStats f = cell_stats(*fast, one);
      for (const Cell* slow : with_label(task, chain)) {
        const CellLabelStats d = cell_stats(*slow, chain);
        // Nothing to match when the DDPM policy never succeeded.
        const char* matched = d.max.mean <= 0                             ? "n/a"
                              : f.max.mean >= d.max.mean - kMatchedMargin ? "yes"
                                                                          : "no";
        const bool incomplete = !fast->complete() || !slow->complete();
        const std::set<std::string> builds = builds_of({fast, slow});
        if (builds.size() > 1) mixed.insert(builds.begin(), builds.end());
        rows << "| " << task << " | " << cell_value(*fast, "policy") << " | " << fmt(f.max) << " | "
             << fmt(f.ms, "%.1f") << " | " << cell_value(*slow, "policy") << " | " << fmt(d.max)
             << " | " << fmt(d.ms, "%.1f") << " | " << fmt(d.ms.mean / f.ms.mean, "%.1f") << "x"
             << (builds.size() > 1 ? kMixedBuildsMark : "") << " | " << matched
             << (incomplete ? " *" : "") << " |\n";
      }
    }
  }
  if (rows.str().empty()) return;
  w.md << "\n### 1-NFE against the full DDPM chain\n\n"
       << "speed-up = median ms per decision of the DDPM-100 policy / that of the NFE-1 policy "
          "(both with all candidates, measured in the same sweep); matched = the NFE-1 success "
          "(max) is at least the DDPM-100 success minus "
       << fmt(kMatchedMargin) << " (n/a where the DDPM-100 policy never succeeded).\n\n"
       << "| task | NFE 1 method | success (max) | ms | DDPM 100 method | success (max) | ms | "
          "speed-up | matched |\n|---|---|---|---|---|---|---|---|---|\n"
       << rows.str();
  if (!mixed.empty()) write_mixed_builds_note(w.md, mixed);
}

// Success vs NFE, learning curves (mean ± std over seeds at each evaluation of the first NFE)
// and success vs ms per decision, for the cells of `task` ("" = all cells).
void write_sim_figures(ReportWriter& w, const std::vector<Cell>& cells, const std::string& task) {
  // No figures for a task none of whose runs has finished (the tables say so already).
  if (std::none_of(cells.begin(), cells.end(), [&](const Cell& c) {
        return (task.empty() || cell_value(c, "task") == task) && !c.runs.empty();
      })) {
    return;
  }
  const std::string suffix = task.empty() ? "" : "_" + slug(task);
  const std::string where = task.empty() ? "" : " (" + task + ")";
  Figure nfe(w.title("Success vs NFE" + where), "NFE (function evaluations per action)",
             "success rate (mean of the last 3 evaluations)");
  Figure curves(w.title("Learning curves" + where + ", each cell's first NFE"), "training step",
                "success rate (mean ± std over seeds)");
  Figure speed(w.title("Success vs decision time" + where), "milliseconds per policy decision",
               "success rate (mean of the last 3)");
  std::vector<std::string> bar_names;
  std::vector<double> bar_values, bar_errors;
  std::string velocity_values;
  nfe.log_x().y_range(0, 1);
  curves.y_range(0, 1);
  speed.log_x().y_range(0, 1);
  for (const Cell& c : cells) {
    if (!task.empty() && cell_value(c, "task") != task) continue;
    const std::vector<std::string> labels = cell_labels(c);
    if (labels.empty()) continue;
    const std::string name = legend_name(c, task);
    std::map<std::string, PlotSeries> by_sampler;
    PlotSeries points{name, {}, {}, {}, {}, false, {}};
    for (const std::string& label : labels) {
      const CellLabelStats s = cell_stats(c, label);
      const std::string sampler = label_sampler(label);
      PlotSeries& line = by_sampler[sampler];
      line.name = name + (sampler.empty() ? "" : " (" + sampler + ")");
      line.x.push_back(label_nfe(label));
      line.y.push_back(s.last3.mean);
      points.x.push_back(s.ms.mean);
      points.y.push_back(s.last3.mean);
      points.point_labels.push_back(label_text(label));
    }
    for (auto& [sampler, line] : by_sampler) nfe.add(line);
    speed.add(points);
    const std::string& first = labels.front();
    PlotSeries curve{name, {}, {}, {}, {}, true, {}};
    const std::vector<EvalPoint>& steps = c.runs.front().evals.at(first);
    for (size_t i = 0; i < steps.size(); ++i) {
      std::vector<double> v;
      for (const RunData& r : c.runs) {
        const auto& p = r.evals.at(first);
        if (i < p.size()) v.push_back(p[i].success);
      }
      const Stat s = stat_of(v);
      curve.x.push_back(static_cast<double>(steps[i].step));
      curve.y.push_back(s.mean);
      curve.low.push_back(std::max(0.0, s.mean - spread(s)));
      curve.high.push_back(std::min(1.0, s.mean + spread(s)));
    }
    curves.add(curve);
    std::vector<double> vc;
    for (const RunData& r : c.runs) {
      if (std::isfinite(r.velocity_change)) vc.push_back(r.velocity_change);
    }
    if (!vc.empty()) {
      const Stat v = stat_of(vc);
      bar_names.push_back(name);
      bar_values.push_back(v.mean);
      bar_errors.push_back(spread(v));
      velocity_values += (velocity_values.empty() ? "" : "; ") + name + " " + fmt(v, "%.3f") +
                         " (" + std::to_string(vc.size()) + " of " + std::to_string(c.runs.size()) +
                         " runs)";
    }
  }
  w.figure(nfe, "success_vs_nfe" + suffix, "success_vs_nfe" + where);
  w.figure(curves, "learning_curves" + suffix, "learning_curves" + where);
  w.figure(speed, "success_vs_ms" + suffix, "success_vs_ms" + where);
  if (!bar_names.empty()) {
    // At the end of training, on the same training windows for every method (evaluate.h).
    Figure velocity(w.title("Velocity change along the sampling path" + where), "cell",
                    kVelocityChangeLabel);
    velocity.bars(bar_names, bar_values, bar_errors);
    // A stochastic chain (DDPM) changes direction at every step, by orders of magnitude more
    // than a flow: on a log axis the flows stay apart.
    const auto [lo, hi] = std::minmax_element(bar_values.begin(), bar_values.end());
    if (*lo > 0 && *hi / *lo > 20) velocity.log_y();
    w.figure(velocity, "velocity_change" + suffix, "velocity_change" + where);
    w.md << "\nVelocity change" << where
         << ", mean ± std over the runs that measured it: " << velocity_values << ".\n";
  }
}

// The one-step diagnostics of the runs that logged them: a table of the last measurement and
// curves over training of the NFE-1 error and of the one-step estimate's bias at the first t.
void write_diagnostics_section(ReportWriter& w, const std::vector<Cell>& cells,
                               const std::string& task) {
  auto measured = [&](const Cell& c) {
    return (task.empty() || cell_value(c, "task") == task) && !c.runs.empty() &&
           std::all_of(c.runs.begin(), c.runs.end(),
                       [](const RunData& r) { return !r.diagnostics.empty(); });
  };
  if (std::none_of(cells.begin(), cells.end(), measured)) return;
  const std::string suffix = task.empty() ? "" : "_" + slug(task);
  const std::string where = task.empty() ? "" : " (" + task + ")";
  std::vector<int> nfes;
  for (const Cell& c : cells) {
    if (!measured(c)) continue;
    for (const auto& [nfe, e] : c.runs.front().diagnostics.back().per_nfe) {
      if (std::find(nfes.begin(), nfes.end(), nfe) == nfes.end()) nfes.push_back(nfe);
    }
  }
  std::sort(nfes.begin(), nfes.end());
  w.md << "\n## One-step diagnostics" << where << "\n\n"
       << "At the last measurement, on held-out windows (mask/valid), in normalised action units "
          "(mean squared error per element): the one-step estimate x_t + (1 - t) v at the "
          "first t measured (t = eps: the NFE-1 sample from its noise) as bias + noise variance; "
          "the samples' error to the demonstrated actions at each NFE (spread: their variance "
          "over noise draws); grip = share of predicted steps whose gripper command has the "
          "other sign.\n\n| cell | bias (t0) | variance (t0) |";
  for (int nfe : nfes) w.md << " NFE " << nfe << " error (spread) | NFE " << nfe << " grip |";
  w.md << " seeds |\n|---|---|---|";
  for (size_t i = 0; i < nfes.size(); ++i) w.md << "---|---|";
  w.md << "---|\n";
  const std::string first_nfe = nfes.empty() ? "" : std::to_string(nfes.front());
  Figure error(w.title("NFE-" + first_nfe + " action error on held-out windows" + where),
               "training step", "MSE to the demonstration (normalised)");
  Figure bias(w.title("One-step estimate bias at the first t" + where), "training step",
              "bias |E[D] - x1|^2 (normalised)");
  for (const Cell& c : cells) {
    if (!measured(c)) continue;
    auto last = [&](const std::function<double(const DiagnosticsPoint&)>& f) {
      std::vector<double> v;
      for (const RunData& r : c.runs) {
        const double x = f(r.diagnostics.back());
        if (std::isfinite(x)) v.push_back(x);
      }
      return v.empty() ? std::string("n/a") : fmt(stat_of(v), "%.4f");
    };
    auto first_t = [](const DiagnosticsPoint& d, bool variance) {
      if (d.per_t.empty()) return std::nan("");
      return variance ? d.per_t.front().second.second : d.per_t.front().second.first;
    };
    auto of_nfe = [](const DiagnosticsPoint& d, int nfe, int k) {
      auto it = d.per_nfe.find(nfe);
      return it == d.per_nfe.end() ? std::nan("") : it->second[k];
    };
    w.md << "| " << c.name << " | "
         << last([&](const DiagnosticsPoint& d) { return first_t(d, false); }) << " | "
         << last([&](const DiagnosticsPoint& d) { return first_t(d, true); }) << " |";
    for (int nfe : nfes) {
      w.md << " " << last([&](const DiagnosticsPoint& d) { return of_nfe(d, nfe, 0); }) << " ("
           << last([&](const DiagnosticsPoint& d) { return of_nfe(d, nfe, 1); }) << ") | "
           << last([&](const DiagnosticsPoint& d) { return of_nfe(d, nfe, 2); }) << " |";
    }
    w.md << " " << seeds_text(c) << " |\n";
    // Curves over the measurements the seeds share, mean +- std.
    const std::string name = legend_name(c, task);
    auto curve = [&](const std::function<double(const DiagnosticsPoint&)>& f) {
      PlotSeries line{name, {}, {}, {}, {}, true, {}};
      size_t points = c.runs.front().diagnostics.size();
      for (const RunData& r : c.runs) points = std::min(points, r.diagnostics.size());
      for (size_t i = 0; i < points; ++i) {
        std::vector<double> v;
        for (const RunData& r : c.runs) v.push_back(f(r.diagnostics[i]));
        const Stat s = stat_of(v);
        if (!std::isfinite(s.mean)) continue;
        line.x.push_back(static_cast<double>(c.runs.front().diagnostics[i].step));
        line.y.push_back(s.mean);
        line.low.push_back(std::max(0.0, s.mean - spread(s)));
        line.high.push_back(s.mean + spread(s));
      }
      return line;
    };
    if (!nfes.empty()) {
      error.add(curve([&](const DiagnosticsPoint& d) { return of_nfe(d, nfes.front(), 0); }));
    }
    bias.add(curve([&](const DiagnosticsPoint& d) { return first_t(d, false); }));
  }
  w.figure(error, "diagnostics_nfe_error" + suffix, "diagnostics_nfe_error" + where);
  w.figure(bias, "diagnostics_bias" + suffix, "diagnostics_bias" + where);
}

void write_toy_section(ReportWriter& w, const std::vector<Cell>& cells) {
  std::vector<int> nfes;
  for (const Cell& c : cells) {
    for (const RunData& r : c.runs) {
      for (int n : r.nfe) {
        if (std::find(nfes.begin(), nfes.end(), n) == nfes.end()) nfes.push_back(n);
      }
    }
  }
  std::sort(nfes.begin(), nfes.end());
  w.md << "\n## Toy tasks: sliced Wasserstein to the ground truth (lower is better)\n\n| cell |";
  for (int n : nfes) w.md << " NFE " << n << " |";
  w.md << " velocity change | seeds |\n|---|";
  for (size_t i = 0; i < nfes.size() + 2; ++i) w.md << "---|";
  w.md << "\n";
  Figure sw(w.title("Sliced Wasserstein to the ground truth vs NFE"),
            "NFE (function evaluations per sample)",
            "sliced Wasserstein-2 (mean ± std over seeds)");
  sw.log_x();
  std::vector<std::string> bar_names;
  std::vector<double> bar_values, bar_errors;
  for (const Cell& c : cells) {
    if (!has_toy_runs(c)) continue;
    w.md << "| " << c.name;
    PlotSeries line{c.name, {}, {}, {}, {}, true, {}};
    for (int n : nfes) {
      std::vector<double> v;
      for (const RunData& r : c.runs) {
        for (size_t i = 0; i < r.nfe.size(); ++i) {
          if (r.nfe[i] == n) v.push_back(r.sw[i]);
        }
      }
      const Stat s = stat_of(v);
      w.md << " | " << fmt(s, "%.3f");
      if (s.n > 0) {
        line.x.push_back(n);
        line.y.push_back(s.mean);
        line.low.push_back(s.mean - spread(s));
        line.high.push_back(s.mean + spread(s));
      }
    }
    std::vector<double> vc;
    for (const RunData& r : c.runs) vc.push_back(r.velocity_change);
    const Stat v = stat_of(vc);
    w.md << " | " << fmt(v, "%.3f") << " | " << seeds_text(c) << " |\n";
    sw.add(line);
    bar_names.push_back(c.name);
    bar_values.push_back(v.mean);
    bar_errors.push_back(spread(v));
  }
  Figure velocity(w.title("Velocity change along the sampling path"), "cell", kVelocityChangeLabel);
  velocity.bars(bar_names, bar_values, bar_errors);
  w.figure(sw, "toy_sw_vs_nfe", "toy_sw_vs_nfe");
  w.figure(velocity, "toy_velocity_change", "toy_velocity_change");
}

// One term's curves for the cells of `task` ("" = every cell); none when no cell logged it.
void write_loss_figure(ReportWriter& w, const std::vector<Cell>& cells, const std::string& term,
                       const std::string& task) {
  const std::string where = task.empty() ? "" : " (" + task + ")";
  Figure f(w.title("Training term '" + term + "'" + where), "training step",
           term + " (mean ± std over seeds)");
  f.log_y();
  bool any = false;
  for (const Cell& c : cells) {
    if (!task.empty() && cell_value(c, "task") != task) continue;
    std::map<int64_t, std::vector<double>> at;
    for (const RunData& r : c.runs) {
      const auto it = r.terms.find(term);
      if (it == r.terms.end()) continue;
      for (const auto& [step, value] : it->second) {
        if (std::isfinite(value)) at[step].push_back(value);
      }
    }
    if (at.empty()) continue;
    PlotSeries line{legend_name(c, task), {}, {}, {}, {}, true, {}};
    for (const auto& [step, values] : at) {
      const Stat st = stat_of(values);
      line.x.push_back(static_cast<double>(step));
      line.y.push_back(st.mean);
      line.low.push_back(st.mean - spread(st));
      line.high.push_back(st.mean + spread(st));
    }
    f.add(line);
    any = true;
  }
  if (!any) return;
  const std::string suffix = task.empty() ? "" : "_" + slug(task);
  w.figure(f, "loss_" + slug(term) + suffix, "loss curve: " + term + where);
}

// Loss curves: one figure per logged term (every numeric key of the loss lines, and of lines
// of their own such as a validation loss), a line per cell: the mean over its seeds at each
// logged step with a band of +- one std, on a log axis (the terms fall by decades).
void write_loss_curves(ReportWriter& w, const std::vector<Cell>& cells) {
  std::set<std::string> names;
  for (const Cell& c : cells) {
    for (const RunData& r : c.runs) {
      for (const auto& [term, values] : r.terms) names.insert(term);
    }
  }
  if (names.empty()) return;
  // The total first, then the terms in name order.
  std::vector<std::string> terms(names.begin(), names.end());
  std::stable_partition(terms.begin(), terms.end(),
                        [](const std::string& t) { return t == "loss"; });
  w.md << "\n## Loss curves\n\nEach logged term of metrics.jsonl over training: mean over a cell's "
          "seeds at each logged step, the band ± one std; log axis where every value is "
          "positive.\n";
  // One figure per task when the cells have tasks, as for the success figures: the terms of
  // different tasks are not on one scale, and a legend of every cell would not fit.
  std::vector<std::string> tasks;
  for (const Cell& c : cells) {
    const std::string t = cell_value(c, "task");
    if (!t.empty() && std::find(tasks.begin(), tasks.end(), t) == tasks.end()) tasks.push_back(t);
  }
  if (tasks.empty()) tasks.push_back("");
  for (const std::string& task : tasks) {
    for (const std::string& term : terms) {
      write_loss_figure(w, cells, term, task);
    }
  }
}

// Time to policy: per cell and label, the first evaluation at or above the threshold.
void write_time_to_threshold(ReportWriter& w, const std::vector<Cell>& cells, double threshold) {
  w.md
      << "\n## Time to success >= " << fmt(threshold) << "\n\n"
      << "The first evaluation whose success reached " << fmt(threshold)
      << ": its step, epoch and wall minutes from the empty run directory (training, the "
         "evaluations before it and this one; the training processes' clocks added up over "
         "resumed segments, without the time a killed segment ran past its last checkpoint); "
         "mean ± std over the seeds that reached it. reached = seeds that reached it / "
         "seeds.\n\n"
      << "| cell | sampler, NFE | reached | step | epoch | wall min |\n|---|---|---|---|---|---|\n";
  for (const Cell& c : cells) {
    if (!has_sim_runs(c)) continue;
    for (const std::string& label : cell_labels(c)) {
      std::vector<double> steps, epochs, minutes;
      for (const RunData& r : c.runs) {
        const EvalPoint* p = first_at(r.evals.at(label), threshold);
        if (p == nullptr) continue;
        steps.push_back(static_cast<double>(p->step));
        if (!std::isnan(p->epoch)) epochs.push_back(p->epoch);
        if (!std::isnan(p->minutes)) minutes.push_back(p->minutes);
      }
      w.md << "| " << c.name << " | " << label_text(label) << " | " << steps.size() << "/"
           << c.runs.size() << " | " << fmt(stat_of(steps), "%.0f") << " | "
           << fmt(stat_of(epochs), "%.1f") << " | " << fmt(stat_of(minutes), "%.1f") << " |\n";
    }
  }
}

// UserError naming a term of `loss_below` that no run logged (before any file is written).
void check_loss_terms(const std::vector<Cell>& cells,
                      const std::vector<std::pair<std::string, double>>& loss_below) {
  std::set<std::string> logged;
  for (const Cell& c : cells) {
    for (const RunData& r : c.runs) {
      for (const auto& [term, values] : r.terms) logged.insert(term);
    }
  }
  for (const auto& [term, level] : loss_below) {
    if (logged.count(term)) continue;
    std::string names;
    for (const std::string& t : logged) names += (names.empty() ? "" : ", ") + t;
    throw UserError("report: no run logged a loss term '" + term +
                    "' (logged: " + (names.empty() ? "none" : names) + ")");
  }
}

// Per cell and (term, level): the first logged step at which the term fell below the level.
void write_loss_milestones(ReportWriter& w, const std::vector<Cell>& cells,
                           const std::vector<std::pair<std::string, double>>& loss_below) {
  w.md << "\n## Loss milestones\n\n"
       << "The first logged step at which a loss term of metrics.jsonl fell below the level; "
          "mean ± std over the seeds that reached it.\n\n"
       << "| cell | term < level | reached | first step |\n|---|---|---|---|\n";
  for (const Cell& c : cells) {
    for (const auto& [term, level] : loss_below) {
      std::vector<double> steps;
      for (const RunData& r : c.runs) {
        const double step = first_below(r, term, level);
        if (!std::isnan(step)) steps.push_back(step);
      }
      w.md << "| " << c.name << " | " << term << " < " << fmt(level, "%g") << " | " << steps.size()
           << "/" << c.runs.size() << " | " << fmt(stat_of(steps), "%.0f") << " |\n";
    }
  }
}

// One CSV row per run and label (simulated) or NFE (toy).
void write_csv(ReportWriter& w, const std::vector<Cell>& cells, double threshold) {
  w.csv << "job,cell,seed,label,max_success,last3_success,decision_ms,epochs_to_half_max,"
           "sliced_wasserstein,train_s,threshold,threshold_step,threshold_minutes\n";
  for (const Cell& c : cells) {
    for (const RunData& r : c.runs) {
      const std::string head = r.name + ",\"" + c.name + "\"," + r.seed + ",";
      for (const std::string& label : r.labels) {
        const RunScores s = scores(r.evals.at(label));
        const EvalPoint* first = first_at(r.evals.at(label), threshold);
        w.csv << head << label << "," << fmt(s.max, "%.4f") << "," << fmt(s.last3, "%.4f") << ","
              << fmt(s.ms, "%.3f") << "," << fmt(s.epochs_to_half, "%.2f") << ",,"
              << fmt(r.train_s, "%.1f") << "," << fmt(threshold, "%g") << ","
              << (first ? std::to_string(first->step) : "n/a") << ","
              << (first ? fmt(first->minutes, "%.2f") : "n/a") << "\n";
      }
      for (size_t i = 0; i < r.nfe.size(); ++i) {
        w.csv << head << "nfe" << r.nfe[i] << ",,,,," << fmt(r.sw[i], "%.5f") << ","
              << fmt(r.train_s, "%.1f") << ",,,\n";
      }
    }
  }
}

// HTML-escaped text, with the report's inline markdown: `code` and **bold**.
std::string html_inline(const std::string& text) {
  std::string out;
  bool code = false, bold = false;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '`') {
      out += code ? "</code>" : "<code>";
      code = !code;
    } else if (!code && c == '*' && i + 1 < text.size() && text[i + 1] == '*') {
      out += bold ? "</strong>" : "<strong>";
      bold = !bold;
      ++i;
    } else if (c == '<') {
      out += "&lt;";
    } else if (c == '>') {
      out += "&gt;";
    } else if (c == '&') {
      out += "&amp;";
    } else if (c == '"') {
      out += "&quot;";
    } else {
      out += c;
    }
  }
  if (code) out += "</code>";
  if (bold) out += "</strong>";
  return out;
}

// report.html: report.md as one page (headings, paragraphs, lists, tables, figures), made from
// the markdown so that the two never say different things. Everything it links (figures, the
// CSV, the LaTeX tables) is a relative path inside the report folder, so the folder can be
// moved or archived whole.
std::string report_html(const std::string& markdown, bool with_tex) {
  std::ostringstream h;
  std::string title = "efflow report";
  if (markdown.rfind("# ", 0) == 0) title = markdown.substr(2, markdown.find('\n') - 2);
  h << "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>"
    << html_inline(title) << "</title>\n<style>\n"
    << "body{font-family:sans-serif;margin:2em auto;max-width:1100px;padding:0 1em;"
       "color:#222;background:#fff;line-height:1.4}\n"
       "table{border-collapse:collapse;margin:1em 0;font-size:0.9em}\n"
       "th,td{border:1px solid #bbb;padding:0.25em 0.6em;text-align:left}\n"
       "th{background:#eee}\nimg{max-width:100%;border:1px solid #ddd}\n"
       "code{background:#f3f3f3;padding:0 0.2em}\n</style>\n</head>\n<body>\n"
    << "<p>Files: <a href=\"report.md\">report.md</a> · <a href=\"results.csv\">results.csv</a>"
    << (with_tex ? " · <a href=\"tables.tex\">tables.tex</a>" : "") << "</p>\n";
  std::istringstream in(markdown);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  auto cells_of = [](const std::string& row) {
    std::vector<std::string> cells;
    std::string inner = row.substr(1, row.size() >= 2 && row.back() == '|' ? row.size() - 2 : 1);
    std::stringstream stream(inner);
    for (std::string cell; std::getline(stream, cell, '|');) {
      const size_t a = cell.find_first_not_of(' '), b = cell.find_last_not_of(' ');
      cells.push_back(a == std::string::npos ? "" : cell.substr(a, b - a + 1));
    }
    return cells;
  };
  std::string paragraph;
  auto flush = [&] {
    if (!paragraph.empty()) h << "<p>" << html_inline(paragraph) << "</p>\n";
    paragraph.clear();
  };
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::string& line = lines[i];
    if (line.empty()) {
      flush();
    } else if (line[0] == '#') {
      flush();
      const size_t level = std::min<size_t>(line.find_first_not_of('#'), 6);
      h << "<h" << level << ">" << html_inline(line.substr(std::min(line.size(), level + 1)))
        << "</h" << level << ">\n";
    } else if (line.rfind("![", 0) == 0 && line.find("](") != std::string::npos) {
      flush();
      const size_t mid = line.find("](");
      const std::string alt = line.substr(2, mid - 2);
      const std::string src = line.substr(mid + 2, line.rfind(')') - mid - 2);
      h << "<figure><a href=\"" << html_inline(src) << "\"><img src=\"" << html_inline(src)
        << "\" alt=\"" << html_inline(alt) << "\"></a></figure>\n";
    } else if (line[0] == '|') {
      flush();
      h << "<table>\n";
      bool header = i + 1 < lines.size() && lines[i + 1].rfind("|---", 0) == 0;
      for (; i < lines.size() && !lines[i].empty() && lines[i][0] == '|'; ++i) {
        if (lines[i].rfind("|---", 0) == 0) continue;
        const char* tag = header ? "th" : "td";
        h << "<tr>";
        for (const std::string& cell : cells_of(lines[i])) {
          h << "<" << tag << ">" << html_inline(cell) << "</" << tag << ">";
        }
        h << "</tr>\n";
        header = false;
      }
      --i;
      h << "</table>\n";
    } else if (line.rfind("- ", 0) == 0) {
      flush();
      h << "<ul>\n";
      for (; i < lines.size() && lines[i].rfind("- ", 0) == 0; ++i) {
        h << "<li>" << html_inline(lines[i].substr(2)) << "</li>\n";
      }
      --i;
      h << "</ul>\n";
    } else {
      paragraph += (paragraph.empty() ? "" : " ") + line;
    }
  }
  flush();
  h << "</body>\n</html>\n";
  return h.str();
}

// Every section after the header, and the files.
ReportSummary write_report(ReportWriter& w, const std::vector<Cell>& cells,
                           const ReportOptions& options) {
  if (std::any_of(cells.begin(), cells.end(), has_sim_runs)) {
    write_sim_tables(w, cells);
    write_time_to_threshold(w, cells, options.threshold);
    std::vector<std::string> tasks, methods;
    for (const Cell& c : cells) {
      const std::string t = cell_value(c, "task"), p = cell_value(c, "policy");
      if (!t.empty() && std::find(tasks.begin(), tasks.end(), t) == tasks.end()) tasks.push_back(t);
      if (!p.empty() && std::find(methods.begin(), methods.end(), p) == methods.end()) {
        methods.push_back(p);
      }
    }
    if (!tasks.empty() && !methods.empty()) {
      write_method_task_tables(w, cells, tasks, methods);
      write_speedup_section(w, cells, tasks);
    }
    // Figures: one set per task when there are tasks, else one.
    for (const std::string& task : tasks.empty() ? std::vector<std::string>{""} : tasks) {
      write_sim_figures(w, cells, task);
      write_diagnostics_section(w, cells, task);
    }
  }
  if (std::any_of(cells.begin(), cells.end(), has_toy_runs)) write_toy_section(w, cells);
  if (std::none_of(cells.begin(), cells.end(), has_sim_runs) &&
      std::none_of(cells.begin(), cells.end(), has_toy_runs)) {
    w.md << "\nNo evaluations yet: no run evaluated during training and none has an eval.json "
            "(a toy run gets one from `efflow eval RUN_DIR`), so there are loss curves only.\n";
  }
  write_loss_curves(w, cells);
  if (!options.loss_below.empty()) write_loss_milestones(w, cells, options.loss_below);

  write_csv(w, cells, options.threshold);
  write_file_atomically((fs::path(w.out_dir) / "results.csv").string(), w.csv.str());
  if (!w.tex.str().empty()) {
    write_file_atomically((fs::path(w.out_dir) / "tables.tex").string(), w.tex.str());
  }
  w.summary.markdown = (fs::path(w.out_dir) / "report.md").string();
  write_file_atomically(w.summary.markdown, w.md.str());
  w.summary.html = (fs::path(w.out_dir) / "report.html").string();
  write_file_atomically(w.summary.html, report_html(w.md.str(), !w.tex.str().empty()));
  return w.summary;
}

// The checks of the options against the runs, then the folder: bad input leaves no folder.
void create_report_folder(const std::string& out_dir, const std::vector<Cell>& cells,
                          const ReportOptions& options) {
  check_loss_terms(cells, options.loss_below);
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) throw UserError(out_dir + ": cannot create the report folder: " + ec.message());
}

// Scalars as "path=text"; lists of scalars as one "path=[a, b]"; maps and other lists below.
void flatten_config(const ConfigNode& node, std::map<std::string, std::string>& out) {
  if (node.is_map()) {
    for (size_t i = 0; i < node.size(); ++i) flatten_config(node[i], out);
    return;
  }
  if (node.is_list()) {
    bool scalars = true;
    for (size_t i = 0; i < node.size(); ++i)
      scalars = scalars && !node[i].is_map() && !node[i].is_list();
    if (!scalars) {
      for (size_t i = 0; i < node.size(); ++i) flatten_config(node[i], out);
      return;
    }
    std::string text = "[";
    for (size_t i = 0; i < node.size(); ++i) text += (i ? ", " : "") + node[i].text();
    out[node.path()] = text + "]";
    return;
  }
  out[node.path()] = node.is_null() ? "null" : node.text();
}

// Plain runs, grouped by their configs without train.seed and the ignored keys; each cell is
// labelled by the keys whose values differ between cells.
// Cell names longer than this (in characters) are replaced by the experiment's name where it
// tells the cells apart: a legend entry or table cell stays on one short line.
constexpr size_t kLongCellName = 40;

// `subject` is set to what was run, for the figures' titles: the runs' experiment names.
std::vector<Cell> collect_run_cells(const std::vector<std::string>& run_dirs,
                                    const ReportOptions& options, std::string* subject) {
  struct Run {
    std::string dir, seed, steps;
    std::map<std::string, std::string> config;
  };
  std::vector<Run> runs;
  // One run given twice (or by two paths) would count as two seeds of its cell.
  std::map<std::string, std::string> seen;  // canonical path -> the path as given
  for (const std::string& dir : run_dirs) {
    const fs::path config = fs::path(dir) / "config.yaml";
    std::error_code ec;
    const std::string canonical = fs::weakly_canonical(dir, ec).string();
    if (!ec) {
      const auto [it, added] = seen.emplace(canonical, dir);
      if (!added) {
        throw UserError("'" + dir + "': the same run as '" + it->second +
                        "' (each run counts once: give it once)");
      }
    }
    if (is_sweep_dir(dir)) {
      throw UserError("'" + dir + "': a sweep directory is reported on its own (efflow report " +
                      dir + "), not beside other directories");
    }
    if (!fs::is_regular_file(fs::path(dir) / "metrics.jsonl") || !fs::is_regular_file(config)) {
      throw UserError("'" + dir + "': not a run directory of efflow train or a sweep directory " +
                      "(expected config.yaml and metrics.jsonl, or sweep.json, in it)");
    }
    Run run{dir, "", "", {}};
    Config loaded = Config::load(config.string());
    // Compared resolved, so that a run whose config.yaml predates the listed defaults groups
    // with the later runs of its setting.
    if (loaded.find("task") && loaded.find("policy")) {
      loaded = resolved_experiment_config(loaded, Registry::global());
    }
    flatten_config(loaded.root(), run.config);
    if (run.config.count("train.steps")) run.steps = run.config.at("train.steps");
    const auto seed = run.config.find(kSeedKey);
    if (seed != run.config.end()) {
      run.seed = seed->second;
      run.config.erase(seed);
    }
    for (const std::string& key : options.ignore_keys) run.config.erase(key);
    runs.push_back(std::move(run));
  }
  // The keys that tell the groups apart: those whose value (or absence) is not the same in
  // every run.
  std::set<std::string> keys, differing;
  for (const Run& r : runs) {
    for (const auto& [k, v] : r.config) keys.insert(k);
  }
  for (const std::string& k : keys) {
    auto value = [&](const Run& r) {
      const auto it = r.config.find(k);
      return it == r.config.end() ? std::string("(unset)") : it->second;
    };
    for (const Run& r : runs) {
      if (value(r) != value(runs.front())) differing.insert(k);
    }
  }
  std::vector<Cell> cells;
  for (const Run& run : runs) {
    std::vector<std::pair<std::string, std::string>> labels;
    for (const std::string& k : differing) {
      const auto it = run.config.find(k);
      labels.emplace_back(k, it == run.config.end() ? "(unset)" : it->second);
    }
    Cell& cell = cell_for(cells, labels);
    ++cell.jobs;
    RunData data = read_run(run.dir);
    data.seed = run.seed;
    data.planned_steps = std::strtoll(run.steps.c_str(), nullptr, 10);  // 0 when not a number
    cell.runs.push_back(std::move(data));
  }
  // Runs of different experiments differ in many keys (the objective's parameters, the
  // sampler's, ...): when the experiment names alone tell the cells apart, a cell is named by
  // its experiment, and the keys are listed once in the report's header (Cell::details).
  std::set<std::string> names;
  for (const Run& run : runs) {
    const auto it = run.config.find("name");
    names.insert(it == run.config.end() ? "(unset)" : it->second);
  }
  const bool long_names = std::any_of(cells.begin(), cells.end(),
                                      [](const Cell& c) { return c.name.size() > kLongCellName; });
  if (differing.count("name") && long_names && names.size() == cells.size()) {
    for (Cell& cell : cells) {
      cell.details = cell.name;
      cell.name = cell_value(cell, "name");
    }
  }
  std::string text;
  for (const std::string& n : names) text += (text.empty() ? "" : ", ") + n;
  *subject = std::to_string(runs.size()) + (runs.size() == 1 ? " run of " : " runs of ") +
             shorten_label(text, 48);
  return cells;
}

}  // namespace

void read_run_files(const std::string& run_dir) { (void)read_run(run_dir); }

ReportSummary write_sweep_report(const std::string& dir, const std::string& out_dir,
                                 const ReportOptions& options) {
  const SweepSpec spec = read_sweep_dir(dir);
  const std::vector<Cell> cells = collect_cells(dir, spec);
  create_report_folder(out_dir, cells, options);
  ReportWriter w;
  w.dir = dir;
  w.out_dir = out_dir;
  w.subject = "sweep " + spec.name;
  w.summary.cells = static_cast<int>(cells.size());
  write_header(w, spec, cells, options);
  return write_report(w, cells, options);
}

ReportSummary write_runs_report(const std::vector<std::string>& run_dirs,
                                const std::string& out_dir, const ReportOptions& options) {
  if (run_dirs.empty()) throw UserError("report: no run directories given");
  std::string subject;
  const std::vector<Cell> cells = collect_run_cells(run_dirs, options, &subject);
  create_report_folder(out_dir, cells, options);
  ReportWriter w;
  w.out_dir = out_dir;
  w.subject = subject;
  w.summary.cells = static_cast<int>(cells.size());
  w.md << "# Report of " << run_dirs.size() << " training runs\n\n(`efflow report";
  for (const std::string& d : run_dirs) w.md << " " << d;
  w.md << options_text(options) << " --out " << out_dir << "`, " << now_text()
       << ".) Runs are grouped into cells by their config.yaml without `" << kSeedKey << "`";
  for (const std::string& k : options.ignore_keys) w.md << ", `" << k << "`";
  w.md << "; each cell is mean ± sample std over its runs' seeds.\n\n"
       << "| run | cell | seed | steps logged / train.steps |\n|---|---|---|---|\n";
  for (const Cell& c : cells) {
    for (const RunData& r : c.runs) {
      w.md << "| " << r.name << " | " << c.name << " | " << r.seed << " | " << r.steps << " / "
           << r.planned_steps << (r.steps < r.planned_steps ? " (stopped or still running)" : "")
           << " |\n";
    }
  }
  if (std::any_of(cells.begin(), cells.end(), [](const Cell& c) { return !c.details.empty(); })) {
    w.md << "\nCells are named by their experiment; the config keys in which they differ:\n\n"
         << "| cell | keys |\n|---|---|\n";
    for (const Cell& c : cells) w.md << "| " << c.name << " | " << c.details << " |\n";
  }
  return write_report(w, cells, options);
}

}  // namespace efflow
