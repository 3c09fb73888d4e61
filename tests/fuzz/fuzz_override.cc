// libFuzzer target: command-line overrides (`key.path=VALUE`, VALUE in YAML) applied to a
// resolved experiment config. The input is split at newlines, one override per line (at most
// 16), each applied with Config::apply_override; the result is validated against the
// experiment schema (plugin blocks: only `type:`) and its dump must load again unchanged.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "efflow/config/config.h"
#include "efflow/registry/schema.h"
#include "fuzz_util.h"

namespace {

// `efflow config configs/experiments/toy_cfm.yaml`: the resolved config overrides apply to.
constexpr const char* kBase = R"(train:
  steps: 4000
  batch_size: 256
  lr: 1.0e-3
  seed: 0
  log_every: 200
  checkpoint_every: 0
  warmup_steps: 200
eval:
  nfe: [1, 2, 5, 10]
  samples: 4000
  seed: 1
task:
  type: toy_mixture
  horizon: 1
  train_size: 20000
policy:
  encoder:
    type: state_mlp
  velocity_field:
    type: mlp
    hidden_dims: [256, 256, 256]
    time_embed_dim: 64
  objective:
    type: cfm
name: toy_cfm
)";

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace efflow;
  static const Config base = Config::parse(kBase, "base.yaml");
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::vector<std::string> lines;
  for (size_t start = 0; start <= text.size() && lines.size() < 16;) {
    size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    lines.push_back(text.substr(start, end - start));
    start = end + 1;
  }

  Config config = base;
  bool any = false;
  for (const std::string& line : lines) {
    (void)config_group_folder(line.substr(0, line.find('=')));
    any |= fuzz::attempt([&] { config.apply_override(line); });
  }
  if (!any) return 0;
  fuzz::attempt([&] { experiment_schema().validate(config.root(), nullptr); });

  std::string dumped;
  if (!fuzz::attempt([&] { dumped = config.to_yaml(); })) return 0;
  try {
    const Config again = Config::parse(dumped, "dump.yaml");
    if (!again.root().same_value(config.root())) {
      fuzz::finding("to_yaml() dump after overrides loads as a different config:\n" + dumped);
    }
  } catch (const UserError& error) {
    fuzz::finding(std::string("to_yaml() dump after overrides does not load again: ") +
                  error.what() + "\n" + dumped);
  }
  return 0;
}
