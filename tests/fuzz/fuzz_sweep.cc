// libFuzzer target: a sweep file (load_sweep) written as sweeps/fuzz.yaml of a folder whose other
// entries link to the shipped configs/ folders, so that `experiment: ../experiments/x.yaml`
// and the experiments' defaults resolve as they do for configs/sweeps/. The grid, overrides,
// exclude, include and resources are read and every job is resolved and validated against the
// plugins this build found (without datasets: CI has none); jobs that name no plugin of this
// build are refused with a UserError like any other bad input.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

#include "efflow/lab/sweep.h"
#include "efflow/registry/registry.h"
#include "fuzz_util.h"

namespace {

namespace fs = std::filesystem;

// /tmp/efflow_fuzz_sweep_<pid>/ with links to every folder of the shipped configs/ but sweeps/.
const fs::path& sweep_folder() {
  static const fs::path folder = [] {
    const fs::path dir = efflow::fuzz::temp_path("sweep", "");
    fs::remove_all(dir);
    fs::create_directories(dir / "sweeps");
    for (const auto& entry : fs::directory_iterator(EFFLOW_SOURCE_DIR "/configs")) {
      if (entry.is_directory() && entry.path().filename() != "sweeps") {
        fs::create_directory_symlink(entry.path(), dir / entry.path().filename());
      }
    }
    return dir;
  }();
  return folder;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace efflow;
  const std::string file = (sweep_folder() / "sweeps" / "fuzz.yaml").string();
  fuzz::write_file(file, data, size);
  SweepSpec spec;
  if (!fuzz::attempt([&] {
        spec = load_sweep(file, Registry::global(), ValidationOptions{/*require_data=*/false});
      })) {
    return 0;
  }
  if (spec.jobs.empty()) fuzz::finding("load_sweep returned a sweep without jobs");
  if (spec.jobs.size() > kMaxSweepJobs) fuzz::finding("a sweep above kMaxSweepJobs was expanded");
  for (size_t i = 0; i < spec.jobs.size(); ++i) {
    if (spec.jobs[i].index != static_cast<int>(i)) fuzz::finding("jobs out of order");
  }
  return 0;
}
