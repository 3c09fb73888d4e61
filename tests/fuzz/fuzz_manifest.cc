// libFuzzer target: a sweep manifest (sweep.json, which README invites copying from archived
// sweeps) read by read_sweep_dir from a temporary sweep directory, then what `sweep status`,
// `sweep run-job` and reports ask of each job: its state, run folder, log and last log line,
// and sweep_job_at at and beyond both ends. A job name that leads out of the directory is a
// finding: the reader must have refused it.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

#include "efflow/lab/sweep.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace efflow;
  namespace fs = std::filesystem;
  static const std::string dir = [] {
    const std::string d = fuzz::temp_path("manifest", "");
    fs::remove_all(d);
    fs::create_directories(fs::path(d) / "jobs");
    return d;
  }();
  fuzz::write_file((fs::path(dir) / "sweep.json").string(), data, size);
  SweepSpec spec;
  if (!fuzz::attempt([&] { spec = read_sweep_dir(dir); })) return 0;
  const fs::path runs = fs::weakly_canonical(fs::path(dir) / "runs");
  for (const SweepJob& job : spec.jobs) {
    const fs::path run = fs::weakly_canonical(job_run_dir(dir, job));
    if (run.parent_path() != runs) fuzz::finding("job name '" + job.name + "' leaves runs/");
    fuzz::attempt([&] { (void)job_state_name(job_state(dir, job)); });
    fuzz::attempt([&] { (void)job_last_log_line(dir, job); });
    (void)job_log_path(dir, job);
  }
  for (int index :
       {-1, 0, static_cast<int>(spec.jobs.size()) - 1, static_cast<int>(spec.jobs.size())}) {
    fuzz::attempt([&] { (void)sweep_job_at(spec, index).name; });
  }
  return 0;
}
