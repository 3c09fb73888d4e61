// `efflow replay FILE [--demo N] [--video out.mp4]`: re-runs demos of a dataset from their
// initial state and actions and reports whether each succeeds again (exit code 0 if all do,
// 1 if not). Physics is deterministic, so every stored demo must.

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>

#include "command.h"
#include "efflow/data/robomimic.h"
#include "efflow/registry/registry.h"
#include "efflow/sim/renderer.h"
#include "efflow/sim/task.h"
#include "efflow/train/collect.h"

namespace efflow::app {
namespace {

struct ReplayArgs {
  std::string file;
  std::optional<int> demo;  // all demos when absent
  std::string video;
  int video_size = 256;
};

Image camera_strip(const Task& task, int size) {
  std::vector<Image> views;
  for (const std::string& camera : task.cameras()) views.push_back(task.render(camera, size, size));
  return sim::hconcat(views);
}

void run_replay(const ReplayArgs& args) {
  if (args.demo && *args.demo < 0)
    throw UserError("--demo " + std::to_string(*args.demo) +
                    ": demo numbers start at 0 (leave --demo out to replay all demos)");
  if (!args.video.empty()) check_output_file("--video", args.video, ".mp4");
  data::RobomimicReader reader(args.file);
  nlohmann::json env_args;
  try {
    env_args = nlohmann::json::parse(reader.env_args_json());
  } catch (const nlohmann::json::exception&) {
    throw UserError("'" + args.file + "': data.env_args is not JSON");
  }
  if (!env_args.contains("env_name") || !env_args["env_name"].is_string())
    throw UserError("'" + args.file + "': data.env_args has no string 'env_name'");
  const std::string task_name = env_args["env_name"];
  std::shared_ptr<Task> task = Registry::global().create<Task>(
      task_name, std::map<std::string, ParamValue>{}, args.file + ": env_args.env_name");
  std::vector<std::string> demos = reader.demo_names();
  if (args.demo) {
    const std::string name = "demo_" + std::to_string(*args.demo);
    if (std::find(demos.begin(), demos.end(), name) == demos.end())
      throw UserError("'" + args.file + "' has no group 'data/" + name + "' (" +
                      std::to_string(demos.size()) + " demos)");
    demos = {name};
  }
  // A replay that fails part way (a bad demo further on) leaves no half video behind: the
  // writer publishes the file only when closed. SIGINT and SIGTERM stop it at the next step,
  // so that the writer's temporary is removed too (a signal's default action would leave it).
  std::unique_ptr<sim::VideoWriter> video;
  const std::atomic<bool>* stop = catch_stop_signals();
  struct Stopped {};
  int failures = 0;
  for (const std::string& demo : demos) {
    const std::function<void(const Task&)> on_step = [&](const Task& t) {
      if (*stop) throw Stopped{};
      if (args.video.empty()) return;
      const Image frame = camera_strip(t, args.video_size);
      if (!video)
        video = std::make_unique<sim::VideoWriter>(args.video, frame.width, frame.height,
                                                   t.control_hz());
      video->write(frame);
    };
    ReplayResult r;
    try {
      r = replay_demo(*task, reader, demo, on_step);
    } catch (const Stopped&) {
      video.reset();
      std::cerr << "efflow replay: stopped by a signal"
                << (args.video.empty() ? "" : "; '" + args.video + "' was not written") << "\n";
      set_exit_code(130);
      return;
    }
    std::cout << demo << ": " << (r.success ? "success" : "FAILED") << " after " << r.steps
              << " steps (largest state deviation " << r.max_state_error << ")\n";
    if (!r.success) ++failures;
  }
  if (video) {
    video->close();
    std::cout << "video: " << args.video << "\n";
  }
  std::cout << (demos.size() - failures) << "/" << demos.size() << " demos succeeded again\n";
  set_exit_code(failures == 0 ? 0 : 1);
}

void setup_replay(CLI::App& parent) {
  auto args = std::make_shared<ReplayArgs>();
  CLI::App* cmd = parent.add_subcommand("replay", "Replay dataset demos and check success");
  cmd->add_option("file", args->file, "robomimic .hdf5 dataset")->required();
  cmd->add_option("--demo", args->demo, "Demo number, 0 or more (default: all demos)");
  cmd->add_option("--video", args->video, "Write an MP4 (.mp4) of the cameras side by side");
  add_int_option(cmd, "--video-size", args->video_size, "Pixels per camera view in the video", 1,
                 kMaxImageSize);
  cmd->callback([args] { run_replay(*args); });
}

}  // namespace
EFFLOW_COMMAND(setup_replay);
}  // namespace efflow::app
