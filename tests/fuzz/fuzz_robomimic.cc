// libFuzzer target: data::RobomimicReader on the input written to a temporary .hdf5 file:
// open, env_args, total, demo names, then per demo num_samples, actions, rewards, dones,
// states, every obs/ key and has(); then the train and valid masks. Each step may refuse the
// file with a UserError and the next step still runs.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "efflow/data/robomimic.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace efflow;
  const std::string& path = fuzz::temp_path("robomimic", ".hdf5");
  fuzz::write_file(path, data, size);

  std::unique_ptr<data::RobomimicReader> reader;
  if (!fuzz::attempt([&] { reader = std::make_unique<data::RobomimicReader>(path); })) return 0;
  fuzz::attempt([&] { (void)reader->env_args_json(); });
  fuzz::attempt([&] { (void)reader->total(); });
  std::vector<std::string> demos;
  fuzz::attempt([&] { demos = reader->demo_names(); });
  if (demos.size() > 8) demos.resize(8);
  for (const std::string& demo : demos) {
    fuzz::attempt([&] { (void)reader->num_samples(demo); });
    for (const char* key : {"actions", "rewards", "dones", "states"}) {
      fuzz::attempt([&] {
        if (reader->has(demo, key)) (void)reader->read(demo, key);
      });
    }
    fuzz::attempt([&] { (void)reader->read(demo, "actions"); });
    std::vector<std::string> keys;
    fuzz::attempt([&] { keys = reader->obs_keys(demo); });
    for (const std::string& key : keys) {
      fuzz::attempt([&] { (void)reader->read(demo, "obs/" + key); });
      fuzz::attempt([&] { (void)reader->has(demo, "next_obs/" + key); });
    }
  }
  for (const char* mask : {"train", "valid"}) {
    fuzz::attempt([&] { (void)reader->mask(mask); });
  }
  return 0;
}
