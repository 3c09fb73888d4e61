// libFuzzer target: one YAML config document (Config::parse, no `defaults:` resolution, so no
// file is read), validated against the experiment schema of the core libraries (plugin blocks:
// only their `type:`, no plugins are loaded), plus the documented round trip of the dump:
// Config::to_yaml must load again on its own and give the same config.
#include <cstddef>
#include <cstdint>
#include <string>

#include "efflow/config/config.h"
#include "efflow/registry/schema.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace efflow;
  const std::string text(reinterpret_cast<const char*>(data), size);
  Config config;
  if (!fuzz::attempt([&] { config = Config::parse(text, "fuzz.yaml"); })) return 0;

  // Read-only accessors over the whole tree.
  fuzz::attempt([&] {
    for (const char* key : {"name", "task", "policy", "train", "eval", "data"}) {
      if (const ConfigNode* node = config.find(key)) (void)node->describe();
    }
    (void)config.find("policy.velocity_field.hidden_dims");
  });
  fuzz::attempt([&] { experiment_schema().validate(config.root(), nullptr, /*partial=*/true); });
  fuzz::attempt([&] { experiment_schema().validate(config.root(), nullptr, /*partial=*/false); });
  for (const auto& [key, section] : experiment_schema().sections()) {
    fuzz::attempt([&, &key = key, &section = section] {
      const ConfigNode* node = config.root().find(key);
      (void)section.params(node ? *node : ConfigNode());
    });
  }

  // The dump reproduces the config (config.h: "it can be loaded again on its own and gives
  // the same config").
  std::string dumped;
  if (!fuzz::attempt([&] { dumped = config.to_yaml(); })) return 0;
  try {
    const Config again = Config::parse(dumped, "dump.yaml");
    if (!again.root().same_value(config.root())) {
      fuzz::finding("to_yaml() dump loads as a different config:\n" + dumped);
    }
  } catch (const UserError& error) {
    fuzz::finding(std::string("to_yaml() dump does not load again: ") + error.what() + "\n" +
                  dumped);
  }
  return 0;
}
