// Sweeps: one YAML file -> a grid of training jobs -> a sweep directory that any backend (a
// local process pool, a Slurm job array) works through, one `efflow sweep run-job` per job.
//
// A sweep file (configs/sweeps/<name>.yaml):
//   experiment: ../experiments/bullet_state.yaml   # found as a `defaults:` entry is
//   overrides: {train: {steps: 4000}}               # every job (optional)
//   grid:                                           # the product, first key slowest
//     policy: [efficientflow, noacc]                # config groups or config paths,
//     train: {seed: [0, 1, 2]}                      #   nested as in configs (train.seed)
//   exclude: [{policy: noacc, train: {seed: 2}}]    # drop jobs matching every key (optional)
//   include: [{policy: equidiff, train: {seed: 0}}] # extra jobs (optional)
//   resources: {threads: 1, memory_mb: 4000, time_min: 60, max_parallel: 2}
//
// The sweep directory: sweep.json (the manifest: job index -> name, overrides, hash of the
// resolved config), sweep.yaml (the file it came from), runs/<name>/ (each job's run
// directory), jobs/<name>.{done,failed,lock} (each job's state), logs/<name>.log.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "efflow/config/config.h"
#include "efflow/registry/registry.h"
#include "efflow/train/experiment.h"

namespace efflow {

struct SweepResources {
  int threads = 0;        // per job (Slurm: --cpus-per-task); 0: local cores / jobs, Slurm 1
  int64_t memory_mb = 0;  // Slurm --mem; 0 = the partition's default
  int64_t time_min = 0;   // Slurm --time; 0 = the partition's default
  int max_parallel = 0;   // jobs at once (Slurm: %N of --array); 0 = no limit
};

struct SweepJob {
  int index = 0;
  std::string name;                    // "003_policy=noacc_seed=0": the run's folder name
  std::vector<std::string> overrides;  // applied to the experiment, in this order
  // The job's own values (grid or include), key -> override text: what reports group by.
  std::vector<std::pair<std::string, std::string>> labels;
  std::string config_hash;  // of the resolved config (hex)
};

struct SweepSpec {
  std::string file;        // the sweep file (absolute)
  std::string name;        // its stem
  std::string experiment;  // absolute path of the base experiment
  std::string text;        // the sweep file's YAML (written to the sweep directory)
  std::vector<SweepJob> jobs;
  SweepResources resources;
};

// The most jobs a sweep may have (grid product, or with its include list). Each job is resolved
// and validated when the file is read, about a millisecond each: a grid above this is refused
// (naming its size) before it is expanded, rather than validated for minutes.
constexpr uint64_t kMaxSweepJobs = 10000;

// Reads a sweep file and expands its grid; every job's config is resolved and validated (the
// first bad one fails naming the job and the key) before anything is written. UserError for a
// grid of more than kMaxSweepJobs jobs.
EFFLOW_EXPORT SweepSpec load_sweep(const std::string& file, const Registry& registry,
                                   const ValidationOptions& validation = {});
// The same from the YAML text of a sweep file; `file` is where it is (or would be): it names the
// sweep and is the folder relative experiment paths start from.
EFFLOW_EXPORT SweepSpec load_sweep_text(const std::string& yaml, const std::string& file,
                                        const Registry& registry,
                                        const ValidationOptions& validation = {});
// The sweep file of `efflow sweep --grid KEY=V1,V2 ... EXPERIMENT`: the experiment and a grid of
// the given keys (dotted as in overrides, values YAML as in a sweep file, split at commas
// outside brackets), so that a grid from the command line goes through load_sweep_text and
// writes the same sweep directory a sweep file does. UserError naming a malformed axis.
EFFLOW_EXPORT std::string grid_sweep_yaml(const std::string& experiment,
                                          const std::vector<std::string>& axes);

// Creates the sweep directory or takes up an existing one. When `dir` already holds a
// manifest, its jobs must all still be in `spec` with the same resolved configs; jobs new in
// `spec` are appended (their names returned in `added`). Otherwise UserError naming the first
// job that changed or went away.
EFFLOW_EXPORT SweepSpec prepare_sweep_dir(const SweepSpec& spec, const std::string& dir,
                                          std::vector<std::string>* added = nullptr);
// The manifest of an existing sweep directory.
EFFLOW_EXPORT SweepSpec read_sweep_dir(const std::string& dir);
// True when `dir` holds a sweep's manifest (sweep.json), as opposed to, e.g., one run.
EFFLOW_EXPORT bool is_sweep_dir(const std::string& dir);

// kStopped: not running and not done, with a checkpoint to resume from (interrupted by a signal
// or a session's end); it runs again like a pending job, from where it stopped.
enum class JobState { kPending, kRunning, kDone, kFailed, kStopped };
EFFLOW_EXPORT const char* job_state_name(JobState state);
EFFLOW_EXPORT JobState job_state(const std::string& dir, const SweepJob& job);
EFFLOW_EXPORT std::string job_run_dir(const std::string& dir, const SweepJob& job);
EFFLOW_EXPORT std::string job_log_path(const std::string& dir, const SweepJob& job);
// The last non-empty line of the job's log (progress bars' carriage returns split lines).
EFFLOW_EXPORT std::string job_last_log_line(const std::string& dir, const SweepJob& job);
// Forgets the failure of every failed job, so that they run again.
EFFLOW_EXPORT int reset_failed_jobs(const std::string& dir, const SweepSpec& spec);

// spec.jobs[index]; UserError "--index: expected 0..N-1" otherwise.
EFFLOW_EXPORT const SweepJob& sweep_job_at(const SweepSpec& spec, int index);

// Exit codes of run_sweep_job.
constexpr int kJobDone = 0, kJobFailed = 1, kJobInterrupted = 3, kJobBusy = 4;
// Runs (or resumes, through the trainer's exact resume) job `index`, then the toy evaluation
// for toy tasks, and marks it done; a job already done returns at once. While it runs it
// holds jobs/<name>.lock. An error marks it failed (the message in jobs/<name>.failed and the
// log). `stop` interrupts it at the next step, resumable.
EFFLOW_EXPORT int run_sweep_job(const std::string& dir, int index, const Registry& registry,
                                const std::atomic<bool>* stop);

struct LocalSweepOptions {
  int jobs = 1;        // worker processes
  int threads = 0;     // per job; 0: max(1, cores / jobs), at most resources.threads
  std::string efflow;  // the efflow binary the workers run
};
// Runs every pending job of the sweep directory on `jobs` worker processes (efflow sweep
// run-job), printing a line per finished job. `stop` (Ctrl-C) stops starting jobs and lets
// the running ones checkpoint. Returns the number of jobs not done at the end.
EFFLOW_EXPORT int run_sweep_local(const std::string& dir, const LocalSweepOptions& options,
                                  const std::atomic<bool>* stop);

// The Slurm job array of the pending jobs: DIR/slurm/array.sh (an sbatch script with
// --array, --cpus-per-task, --mem, --time, logs DIR/logs/slurm_%A_%a.log and a SIGTERM before
// the time limit, on which the job checkpoints and requeues itself). Returns the script path
// and the array's job indices.
struct SlurmArray {
  std::string script;
  std::vector<int> indices;
};
EFFLOW_EXPORT SlurmArray write_slurm_array(const std::string& dir, const std::string& efflow);

}  // namespace efflow
