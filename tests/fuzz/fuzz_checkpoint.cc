// libFuzzer target: nn::load_archive (checkpoint reader) on the input written to a temporary
// .h5 file, then lookups over what was loaded: datasets of the root and of the groups a
// training checkpoint has, and its usual attributes.
#include <cstddef>
#include <cstdint>
#include <string>

#include "efflow/data/checkpoint_file.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace efflow;
  const std::string& path = fuzz::temp_path("checkpoint", ".h5");
  fuzz::write_file(path, data, size);

  nn::Archive archive;
  if (!fuzz::attempt([&] { archive = nn::load_archive(path); })) return 0;
  for (const char* group : {"", "params", "policy/params", "ema/params", "optimizer/exp_avg"}) {
    fuzz::attempt([&] {
      for (const std::string& name : archive.names_in(group)) {
        const std::string key = std::string(group).empty() ? name : std::string(group) + "/" + name;
        (void)archive.get(key).numel();
      }
    });
  }
  for (const char* key : {"step", "ema/optimization_step", "config", "format_version"}) {
    fuzz::attempt([&] { (void)archive.int_attribute(key); });
    fuzz::attempt([&] { (void)archive.double_attribute(key); });
    fuzz::attempt([&] { (void)archive.string_attribute(key); });
  }
  return 0;
}
