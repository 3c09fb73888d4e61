// `efflow sweep FILE|DIR [--backend local|slurm] [--jobs N] [--out DIR] [--dry-run]
// [--retry-failed]`: expands a sweep file into its jobs (each validated first), writes or takes
// up the sweep directory, and works through the pending jobs on local worker processes or
// submits them as a Slurm job array. `efflow sweep --grid KEY=V1,V2 ... EXPERIMENT` is the same
// over a grid given on the command line (a multirun): the grid becomes a sweep file's text in
// memory (grid_sweep_yaml), so it is one code path and one sweep directory format. `efflow sweep
// status DIR` tells each job's state; `efflow sweep run-job DIR --index I` runs one job (what the
// workers and array tasks run).
#include "efflow/lab/sweep.h"

#include <fcntl.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>

#include "command.h"

namespace efflow::app {
namespace {

namespace fs = std::filesystem;

std::string self_executable() {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw UserError("sweep: cannot find the efflow binary (/proc/self/exe)");
  return self.string();
}

struct SweepArgs {
  std::vector<std::string> targets;  // FILE|DIR, or with --grid the axes and the experiment
  bool grid = false;
  std::string backend = "local";
  int jobs = 1;
  std::string out;
  bool dry_run = false;
  bool retry_failed = false;
  // run-job
  std::string dir;
  int index = -1;
  bool log = false;
  bool requeue = false;
  // efflow's own --threads, when given: the threads of each local job (else cores / --jobs,
  // at most resources.threads).
  int threads = 0;
};

void print_status(const std::string& dir, const SweepSpec& spec) {
  std::vector<JobState> states;
  int counts[5] = {0, 0, 0, 0, 0};
  for (const SweepJob& job : spec.jobs) {
    states.push_back(job_state(dir, job));
    ++counts[static_cast<int>(states.back())];
  }
  std::printf("sweep %s (%s): %zu jobs: %d done, %d running, %d stopped, %d failed, %d pending\n",
              spec.name.c_str(), dir.c_str(), spec.jobs.size(), counts[2], counts[1], counts[4],
              counts[3], counts[0]);
  for (size_t i = 0; i < spec.jobs.size(); ++i) {
    const SweepJob& job = spec.jobs[i];
    const JobState state = states[i];
    std::printf("  %-8s %s", job_state_name(state), job.name.c_str());
    if (state == JobState::kFailed || state == JobState::kRunning) {
      std::printf("  | %s", job_last_log_line(dir, job).c_str());
    }
    std::printf("\n");
  }
}

void run_sweep(const SweepArgs& args) {
  if (args.backend != "local" && args.backend != "slurm") {
    throw UserError("--backend: expected local or slurm, got '" + args.backend + "'");
  }
  const Registry& registry = Registry::global();
  std::string dir;
  SweepSpec spec;
  std::vector<std::string> axes, named;
  for (const std::string& t : args.targets) {
    (args.grid && t.find('=') != std::string::npos ? axes : named).push_back(t);
  }
  if (named.size() != 1) {
    throw UserError(args.grid ? "sweep --grid: give KEY=V1,V2 ... and one experiment config"
                              : "sweep: give one sweep file or directory (a grid of KEY=V1,V2 "
                                "over an experiment: --grid)");
  }
  const std::string& target = named.front();
  if (args.grid) {
    if (!fs::is_regular_file(target)) throw UserError(target + ": no such experiment config");
    // Named after the experiment; the file it "is" sits in the sweep directory, where its text
    // is written (sweep.yaml).
    const std::string name = fs::path(target).stem().string() + "_grid";
    const std::string out =
        args.out.empty() ? (fs::path("runs") / "sweeps" / name).string() : args.out;
    spec = load_sweep_text(grid_sweep_yaml(target, axes),
                           (fs::path(out) / (name + ".yaml")).string(), registry);
  }
  if (!args.grid && fs::is_directory(target)) {
    if (!args.out.empty()) throw UserError("--out: the sweep directory is " + target);
    dir = target;
    spec = read_sweep_dir(dir);
  } else {
    if (!args.grid) spec = load_sweep(target, registry);
    dir = args.out.empty() ? (fs::path("runs") / "sweeps" / spec.name).string() : args.out;
    if (args.dry_run) {
      std::printf("sweep %s: %zu jobs, each validated; would write %s\n", spec.name.c_str(),
                  spec.jobs.size(), dir.c_str());
      for (const SweepJob& job : spec.jobs) {
        std::printf("  %s:", job.name.c_str());
        for (const std::string& o : job.overrides) std::printf(" %s", o.c_str());
        std::printf("\n");
      }
      return;
    }
    std::vector<std::string> added;
    const bool existed = fs::exists(fs::path(dir) / "sweep.json");
    spec = prepare_sweep_dir(spec, dir, &added);
    if (existed) {
      std::fprintf(
          stderr, "sweep %s: taking up %s%s\n", spec.name.c_str(), dir.c_str(),
          added.empty() ? "" : (", adding " + std::to_string(added.size()) + " jobs").c_str());
      for (const std::string& name : added) std::fprintf(stderr, "  new job %s\n", name.c_str());
    }
  }
  if (args.retry_failed) {
    std::fprintf(stderr, "sweep: %d failed jobs will run again\n", reset_failed_jobs(dir, spec));
  }
  if (args.backend == "slurm") {
    const SlurmArray array = write_slurm_array(dir, self_executable());
    if (array.indices.empty()) {
      std::printf("sweep %s: no pending jobs\n", spec.name.c_str());
      return;
    }
    const std::string command = "sbatch --parsable " + array.script;
    std::array<char, 256> buffer{};
    FILE* pipe = ::popen(command.c_str(), "r");
    if (!pipe) throw UserError("sweep: cannot run sbatch");
    std::string job_id;
    while (std::fgets(buffer.data(), buffer.size(), pipe)) job_id += buffer.data();
    const int status = ::pclose(pipe);
    while (!job_id.empty() && (job_id.back() == '\n' || job_id.back() == '\r')) job_id.pop_back();
    if (status != 0 || job_id.empty()) {
      throw UserError("sweep: sbatch refused " + array.script +
                      " (is a Slurm cluster up? scripts/local-slurm.sh up)");
    }
    std::printf(
        "submitted Slurm job array %s: %zu jobs (%s); follow with: efflow sweep status %s\n",
        job_id.c_str(), array.indices.size(), array.script.c_str(), dir.c_str());
    return;
  }
  const std::atomic<bool>* stop = catch_stop_signals();
  LocalSweepOptions options;
  options.jobs = args.jobs;
  options.threads = args.threads;
  options.efflow = self_executable();
  const int left = run_sweep_local(dir, options, stop);
  print_status(dir, read_sweep_dir(dir));
  if (*stop) {
    std::fprintf(stderr, "sweep: stopped; run the same command to resume\n");
    set_exit_code(130);
  } else if (left > 0) {
    set_exit_code(1);
  }
}

void run_job(const SweepArgs& args) {
  if (args.log) {
    // The job's own log, appended to by every attempt (local workers and array tasks alike).
    const std::string log =
        job_log_path(args.dir, sweep_job_at(read_sweep_dir(args.dir), args.index));
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (fd < 0) throw UserError(log + ": cannot open the job's log");
    std::fflush(stdout);
    std::fflush(stderr);
    ::dup2(fd, 1);
    ::dup2(fd, 2);
    ::close(fd);
  }
  const int code = run_sweep_job(args.dir, args.index, Registry::global(), catch_stop_signals());
  if (code == kJobInterrupted && args.requeue) {
    const char* job = std::getenv("SLURM_ARRAY_JOB_ID");
    const char* task = std::getenv("SLURM_ARRAY_TASK_ID");
    if (job && task) {
      const std::string requeue = std::string("scontrol requeue ") + job + "_" + task;
      std::fprintf(stderr, "sweep: checkpointed; %s\n", requeue.c_str());
      std::fflush(stderr);
      if (std::system(requeue.c_str()) != 0) std::fprintf(stderr, "sweep: requeue failed\n");
    }
  }
  set_exit_code(code);
}

void setup_sweep(CLI::App& parent) {
  auto args = std::make_shared<SweepArgs>();
  CLI::App* cmd = parent.add_subcommand(
      "sweep", "Run a sweep file's grid of jobs locally or on Slurm (resumable)");
  cmd->add_option("sweep", args->targets,
                  "Sweep file (YAML) or a sweep directory to take up; with --grid: KEY=V1,V2 "
                  "... and an experiment config");
  cmd->add_flag("--grid", args->grid,
                "A grid over an experiment from the command line: efflow sweep --grid "
                "policy=noacc,nonequi train.seed=0,1 EXPERIMENT.yaml");
  cmd->add_option("--backend", args->backend, "local (worker processes) or slurm (a job array)");
  add_int_option(cmd, "--jobs", args->jobs,
                 "Local: worker processes (threads per job: efflow --threads, else cores / N)", 1,
                 kMaxWorkers);
  cmd->add_option("--out", args->out, "Sweep directory (default runs/sweeps/<name>)");
  cmd->add_flag("--dry-run", args->dry_run, "List the jobs (each validated); write nothing");
  cmd->add_flag("--retry-failed", args->retry_failed, "Run failed jobs again");
  const CLI::Option* global_threads = parent.get_option("--threads");
  cmd->callback([cmd, args, global_threads] {
    if (global_threads->count() > 0) args->threads = global_threads->as<int>();
    if (cmd->get_subcommands().empty()) {
      if (args->targets.empty()) throw UserError("sweep: give a sweep file or directory");
      run_sweep(*args);
    }
  });

  CLI::App* status =
      cmd->add_subcommand("status", "Each job's state: pending, running, stopped, done, failed");
  status->add_option("dir", args->dir, "Sweep directory")->required();
  status->callback([args] { print_status(args->dir, read_sweep_dir(args->dir)); });

  CLI::App* job = cmd->add_subcommand("run-job", "Run one job of a sweep directory");
  job->add_option("dir", args->dir, "Sweep directory")->required();
  add_int_option(job, "--index", args->index, "Job index (sweep.json)", 0, INT32_MAX)->required();
  job->add_flag("--log", args->log, "Append output to the job's log (logs/<name>.log)");
  job->add_flag("--requeue", args->requeue,
                "In a Slurm array task: requeue the task when stopped by a signal");
  job->callback([args] { run_job(*args); });
}

}  // namespace
EFFLOW_COMMAND(setup_sweep);
}  // namespace efflow::app
