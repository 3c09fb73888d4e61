// Test fixture: drives lift D0 with a bundle through DecisionRuntime for a few dozen steps and
// writes what the runtime saw and did: recording.txt (each step's inputs, in the bundle's
// order, %.9g so that float32 values read back exactly) and actions.txt (each step's action,
// %.17g). The C and Python examples act from recording.txt and must print actions.txt.
//   make_recording POLICY.efpb OUT_DIR
#include <cstdio>
#include <iostream>
#include <string>

#include "efflow/config/schema.h"
#include "efflow/runtime/bundle.h"
#include "efflow/sim/task.h"

int main(int argc, char** argv) {
  using namespace efflow;
  if (argc != 3) {
    std::cerr << "usage: make_recording POLICY.efpb OUT_DIR\n";
    return 2;
  }
  try {
    const Registry& registry = Registry::global();
    const LoadedPolicy loaded = load_policy_bundle(read_policy_bundle(argv[1]), registry);
    DecisionRuntime runtime(*loaded.policy, loaded.decision);
    ConfigNode block = ConfigNode::map();
    block.set("type", ConfigNode::from_string("lift"));
    const std::shared_ptr<Task> task = create_plugin<Task>(registry, block);
    task->reset(1'000'000'000ull, "D0");
    runtime.reset(0);
    const std::string dir = argv[2];
    FILE* recording = std::fopen((dir + "/recording.txt").c_str(), "w");
    FILE* actions = std::fopen((dir + "/actions.txt").c_str(), "w");
    if (!recording || !actions) throw UserError(dir + ": cannot write the recording");
    std::fprintf(recording, "# lift D0 from seed 1000000000; inputs:");
    for (const ObservationFeature& f : runtime.features()) std::fprintf(recording, " %s", f.key.c_str());
    std::fprintf(recording, "\n");
    for (int step = 0; step < 40; ++step) {
      const ObservationDict observation = task->observe(false);
      bool first = true;
      for (const ObservationFeature& f : runtime.features()) {
        for (float v : observation.at(f.key).f32) {
          std::fprintf(recording, first ? "%.9g" : " %.9g", static_cast<double>(v));
          first = false;
        }
      }
      std::fprintf(recording, "\n");
      const std::span<const double> action = runtime.act(observation);
      for (size_t d = 0; d < action.size(); ++d) std::fprintf(actions, d ? " %.17g" : "%.17g", action[d]);
      std::fprintf(actions, "\n");
      task->step(action);
    }
    std::fclose(recording);
    std::fclose(actions);
  } catch (const UserError& e) {
    std::cerr << "make_recording: " << e.what() << "\n";
    return 2;
  }
  return 0;
}
