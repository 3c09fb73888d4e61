// `efflow render --task T --variant V --seed S --out frame.png`: the initial scene from every
// camera, side by side in one image.
#include <cmath>
#include <filesystem>
#include <iostream>

#include "command.h"
#include "efflow/registry/registry.h"
#include "efflow/sim/renderer.h"
#include "efflow/sim/task.h"

namespace efflow::app {
namespace {

struct RenderArgs {
  std::string task;
  std::string variant = "D0";
  int64_t seed = 0;
  std::string out;
  int size = 256;
  double rotation = 0.0;
  int steps = 0;
};

void run_render(const RenderArgs& args) {
  check_output_file("--out", args.out, ".png");
  std::shared_ptr<Task> task =
      Registry::global().create<Task>(args.task, std::map<std::string, ParamValue>{}, "--task");
  if (!std::isfinite(args.rotation)) {
    throw UserError("--rotation: expected a finite angle in radians, got " +
                    std::to_string(args.rotation));
  }
  task->reset(static_cast<uint64_t>(args.seed), args.variant, args.rotation);
  if (args.steps > 0) {
    std::unique_ptr<Expert> expert = task->make_expert(args.seed);
    for (int i = 0; i < args.steps; ++i) task->step(expert->act(*task));
  }
  if (task->cameras().empty()) throw UserError("task '" + args.task + "' has no cameras");
  std::vector<Image> views;
  for (const std::string& camera : task->cameras())
    views.push_back(task->render(camera, args.size, args.size));
  sim::write_png(sim::hconcat(views), args.out);
  std::cout << "wrote " << args.out << " (";
  for (size_t i = 0; i < task->cameras().size(); ++i)
    std::cout << (i ? ", " : "") << task->cameras()[i];
  std::cout << ")\n";
}

void setup_render(CLI::App& parent) {
  auto args = std::make_shared<RenderArgs>();
  CLI::App* cmd = parent.add_subcommand("render", "Draw a task scene from every camera (PNG)");
  cmd->add_option("--task", args->task, "Task plugin name")->required();
  cmd->add_option("--variant", args->variant, "Task variant");
  add_int_option(cmd, "--seed", args->seed, "Episode seed", 0, 9007199254740992);
  cmd->add_option("--out", args->out, "Output PNG")->required();
  add_int_option(cmd, "--size", args->size, "Pixels per camera view", 1, kMaxImageSize);
  cmd->add_option("--rotation", args->rotation, "Scene rotation about the vertical (rad)");
  add_int_option(cmd, "--expert-steps", args->steps,
                 "Run the scripted expert this many steps first", 0, kMaxSteps);
  cmd->callback([args] { run_render(*args); });
}

}  // namespace
EFFLOW_COMMAND(setup_render);
}  // namespace efflow::app
