// libFuzzer target: a run's eval.json as `efflow report` reads it (read_run_files), beside a
// metrics.jsonl of two evaluations that efflow wrote: toy results (nfe, sliced_wasserstein),
// rollout results and the velocity change; anything else must be a UserError naming the file.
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
    const std::string d = fuzz::temp_path("eval_json", "");
    fs::remove_all(d);
    fs::create_directories(d);
    const std::string metrics =
        "{\"step\":100,\"epoch\":1.0,\"loss\":0.5,\"elapsed_s\":10}\n"
        "{\"step\":100,\"epoch\":1.0,\"eval\":{\"success_nfe1\":0.5,\"decision_ms_nfe1\":2.0},"
        "\"eval_s\":1.0,\"velocity_change\":0.25}\n"
        "{\"step\":200,\"epoch\":2.0,\"loss\":0.25,\"elapsed_s\":20}\n";
    fuzz::write_file((fs::path(d) / "metrics.jsonl").string(),
                     reinterpret_cast<const uint8_t*>(metrics.data()), metrics.size());
    return d;
  }();
  fuzz::write_file((fs::path(run) / "eval.json").string(), data, size);
  fuzz::attempt([&] { read_run_files(run); });
  return 0;
}
