// libFuzzer target: a run's metrics.jsonl as `efflow report` reads it (read_run_files): loss
// lines, evaluations, one-step diagnostics, resumed clocks; lines efflow did not write must be
// refused with a UserError naming the file and line.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

#include "efflow/lab/report.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace efflow;
  namespace fs = std::filesystem;
  static const std::string run = [] {
    const std::string d = fuzz::temp_path("metrics", "");
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
  }();
  fuzz::write_file((fs::path(run) / "metrics.jsonl").string(), data, size);
  fuzz::attempt([&] { read_run_files(run); });
  return 0;
}
