// `efflow collect`: scripted-expert demonstrations of a task, successful episodes only, in
// robomimic's HDF5 layout.
//   efflow collect --task stack --variant D1 --episodes 100 --out data/stack_d1.hdf5
//                  [--images] [--seed S] [--workers N] [--task-option KEY=VALUE ...]
// --task-option sets a parameter of the task plugin (`efflow plugins task/stack` lists them),
// e.g. --task-option expert_modes=single; values are read as YAML, as config overrides are.
// --out is replaced only by a complete file; Ctrl-C or SIGTERM stops collecting, leaves --out
// as it was and exits with code 130.
#include "efflow/train/collect.h"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>

#include "command.h"
#include "efflow/config/config.h"
#include "efflow/data/robomimic.h"
#include "efflow/registry/registry.h"
#include "efflow/registry/schema.h"
#include "efflow/sim/task.h"
#include "efflow/train/progress.h"

namespace efflow::app {
namespace {

struct CollectArgs {
  std::string task;
  std::string variant = "D0";
  int episodes = 10;
  std::string out;
  bool images = false;
  int64_t seed = 0;
  int workers = 1;
  std::vector<std::string> task_options;  // KEY=VALUE
};

// The task's plugin block, {type: --task, KEY: VALUE...}, built as config overrides are, so that
// a bad key or value gets the same one-line error as in an experiment config.
// The errors of an option are placed at the option, which config errors call a "command line
// override": here it is a --task-option.
template <class F>
decltype(auto) as_task_option_error(F&& f) {
  try {
    return std::forward<F>(f)();
  } catch (const UserError& error) {
    const std::string message = error.what(), override_prefix = "command line override ";
    if (message.rfind(override_prefix, 0) != 0) throw;
    throw UserError("--task-option " + message.substr(override_prefix.size()));
  }
}

Config task_block(const CollectArgs& args) {
  Config block;
  block.mutable_root().set("type", ConfigNode::from_string(args.task));
  for (const std::string& option : args.task_options) {
    const size_t equals = option.find('=');
    const std::string key = option.substr(0, equals);
    if (equals == std::string::npos || key.empty() || key == "type" || key == "variant" ||
        key.find('.') != std::string::npos) {
      throw UserError("--task-option '" + option +
                      "': expected KEY=VALUE for a parameter of the task plugin, e.g. "
                      "expert_modes=single (the task and variant are --task and --variant)");
    }
    as_task_option_error([&] { block.apply_override(option); });
  }
  return block;
}

std::shared_ptr<Task> make_task(const Config& block) {
  return as_task_option_error(
      [&] { return create_plugin<Task>(Registry::global(), block.root()); });
}

void run_collect(const CollectArgs& args) {
  // Every option is checked before anything is written, and the demos go to a temporary file
  // that replaces --out only when complete (RobomimicWriter): a bad option, an error or Ctrl-C
  // leaves an existing --out as it was.
  CollectOptions options;
  options.variant = args.variant;
  options.episodes = args.episodes;
  options.seed = static_cast<uint64_t>(args.seed);
  options.with_images = args.images;
  options.workers = args.workers;
  check_collect_options(options);
  check_output_file("--out", args.out, ".hdf5");
  // The task and variant.
  const Config block = task_block(args);
  std::shared_ptr<Task> probe = make_task(block);
  probe->reset(static_cast<uint64_t>(args.seed), args.variant, 0.0);
  nlohmann::json kwargs = nlohmann::json::parse(probe->env_kwargs_json());
  kwargs["variant"] = args.variant;
  kwargs["seed"] = args.seed;
  kwargs["episode_seed"] = "seed * 1000003 + attempt";
  kwargs["images"] = args.images;
  const nlohmann::json env_args = {
      {"env_name", args.task}, {"env_type", "efflow_bullet"}, {"env_kwargs", kwargs}};
  // SIGINT and SIGTERM stop collecting (nothing is written: the demos are in memory until the
  // end) instead of killing the process.
  options.stop = catch_stop_signals();
  data::RobomimicWriter writer(args.out, env_args.dump());

  const auto start = std::chrono::steady_clock::now();
  int64_t samples = 0;
  // A bar on a terminal, a plain line per tenth of the episodes in a log.
  ProgressBar progress("collect " + args.task + " " + args.variant, args.episodes,
                       std::max(1, args.episodes / 10));
  const CollectStats stats =
      collect_demos([&] { return make_task(block); }, options,
                    [&](const data::Demo& d) {
                      writer.add_demo(d);
                      samples += d.size();
                    },
                    [&](int kept, int attempted) {
                      progress.update(kept, "kept, tried " + std::to_string(attempted));
                    });
  progress.finish(std::to_string(stats.kept) + " kept of " + std::to_string(stats.attempted) +
                  " tried" + (stats.stopped ? ", stopped by a signal" : ""));
  if (stats.stopped) {
    std::cerr << "efflow collect: stopped after " << stats.kept << " of " << args.episodes
              << " demos; '" << args.out << "' was not written\n";
    set_exit_code(130);
    return;  // ~RobomimicWriter drops the in-memory file
  }
  writer.finish();
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::cout << "wrote " << stats.kept << " demos (" << samples << " samples) to " << args.out
            << "; expert success " << stats.kept << "/" << stats.attempted << " in " << seconds
            << " s\n";
  if (stats.kept < args.episodes) {
    std::cerr << "efflow collect: only " << stats.kept << " of " << args.episodes
              << " episodes succeeded within " << stats.attempted << " attempts\n";
    set_exit_code(1);
  }
}

void setup_collect(CLI::App& parent) {
  auto args = std::make_shared<CollectArgs>();
  CLI::App* cmd =
      parent.add_subcommand("collect", "Collect scripted-expert demos (robomimic HDF5)");
  cmd->add_option("--task", args->task, "Task plugin name (lift, stack, ...)")->required();
  cmd->add_option("--variant", args->variant, "Task variant (D0, D1, D2)");
  add_int_option(cmd, "--episodes", args->episodes, "Successful episodes to keep", 1, kMaxEpisodes);
  cmd->add_option("--out", args->out, "Output .hdf5 file")->required();
  cmd->add_flag("--images", args->images, "Also store 84x84 camera images");
  add_int_option(cmd, "--seed", args->seed, "Collection seed (episode k uses seed * 1000003 + k)",
                 0, 1000000000000);
  add_int_option(cmd, "--workers", args->workers, "Parallel episode workers", 1, kMaxWorkers);
  cmd->add_option(
      "--task-option", args->task_options,
      "KEY=VALUE: a parameter of the task plugin (repeatable), e.g. expert_modes=single");
  cmd->callback([args] { run_collect(*args); });
}

}  // namespace
EFFLOW_COMMAND(setup_collect);
}  // namespace efflow::app
