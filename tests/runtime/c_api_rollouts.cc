// Success of a policy bundle in its simulated task, acted through the C API (efflow/runtime.h)
// as a robot's program would, with the episodes of `efflow eval`: the same seeds
// (kEvalSeedBase + seed * 100003 + k), the same per-episode sampling seed, the same loop (act,
// step, stop at success or at --max-steps). So its success rate and every episode's outcome
// equal those of `efflow eval RUN --checkpoint C --episodes N --nfe K` for the bundle that
// `efflow export RUN --checkpoint C` wrote: --compare RUN/eval.json checks that, episode by
// episode, and exits 1 on the first difference (tests/runtime/CMakeLists.txt on the fixture;
// benchmarks/results/runtime.md on a trained policy over 50 episodes).
//
// Usage: build/tests/runtime/c_api_rollouts BUNDLE --task lift [--variant D1] [--episodes 50]
//        [--seed 0] [--nfe 1] [--max-steps 0] [--out result.json] [--compare eval.json]
// Prints (or writes) JSON: success_rate, score and per episode seed, success, steps.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "efflow/base/atomic_file.h"
#include "efflow/base/config_node.h"
#include "efflow/base/error.h"
#include "efflow/registry/schema.h"
#include "efflow/runtime/c_api.h"
#include "efflow/sim/task.h"
#include "efflow/train/rollout.h"

namespace efflow {
namespace {

// The C API handle (not efflow::Policy): it closes itself, and every failed call is a
// UserError with the runtime's message.
struct PolicyHandle {
  efflow_policy* handle = nullptr;
  ~PolicyHandle() { efflow_policy_close(handle); }
  void check(efflow_status status, const char* what) const {
    if (status != EFFLOW_OK) {
      throw UserError(std::string(what) + ": " + efflow_policy_error(handle));
    }
  }
};

struct Input {
  std::string name;
  efflow_dtype dtype;
  size_t count;
};

// 0 when eval.json's result at this NFE (its first result when nfe is 0, the bundle's default)
// has the same episodes with the same outcomes; 1, naming the first difference, otherwise.
int compare_with_eval(const std::string& path, const nlohmann::json& ours, int nfe) {
  std::ifstream in(path);
  if (!in) throw UserError(path + ": cannot read");
  const nlohmann::json eval = nlohmann::json::parse(in);
  const nlohmann::json* theirs = nullptr;
  for (const nlohmann::json& r : eval.at("results")) {
    if (nfe == 0 || r.at("nfe").get<int>() == nfe) {
      theirs = &r;
      break;
    }
  }
  if (!theirs) throw UserError(path + ": no result at NFE " + std::to_string(nfe));
  const nlohmann::json& a = ours.at("episode_outcomes");
  const nlohmann::json& b = theirs->at("episodes");
  if (a.size() != b.size()) {
    std::cerr << "c_api_rollouts: " << a.size() << " episodes here, " << b.size() << " in " << path
              << std::endl;
    return 1;
  }
  for (size_t k = 0; k < a.size(); ++k) {
    for (const char* key : {"seed", "success", "steps"}) {
      if (a[k].at(key) != b[k].at(key)) {
        std::cerr << "c_api_rollouts: episode " << k << ": " << key << " " << a[k].at(key).dump()
                  << " here, " << b[k].at(key).dump() << " in " << path << std::endl;
        return 1;
      }
    }
  }
  std::cerr << "c_api_rollouts: the " << a.size() << " episodes equal " << path << "'s (success "
            << ours.at("success_rate").get<double>() << ")" << std::endl;
  return 0;
}

int run(int argc, char** argv) {
  CLI::App app("Success of a policy bundle in its task, acted through the C API");
  std::string bundle, task_type, variant = "D1", out_path;
  int64_t episodes = 50;
  uint64_t seed = 0;
  int nfe = 0, max_steps = 0;
  app.add_option("bundle", bundle, "Policy bundle (efflow export)")->required();
  app.add_option("--task", task_type, "Task plugin (lift, stack, ...)")->required();
  app.add_option("--variant", variant, "Task variant (D0, D1)");
  app.add_option("--episodes", episodes, "Episodes")
      ->check(CLI::Range(int64_t{1}, int64_t{100000}));
  app.add_option("--seed", seed, "Evaluation seed (efflow eval's eval.seed)");
  app.add_option("--nfe", nfe, "Function evaluations per decision (0: the bundle's)")
      ->check(CLI::Range(0, 10000));
  app.add_option("--max-steps", max_steps, "Steps per episode (0: the task's horizon)")
      ->check(CLI::Range(0, 1000000));
  app.add_option("--out", out_path, "Write the JSON here instead of printing it");
  std::string compare_path;
  app.add_option("--compare", compare_path,
                 "eval.json of efflow eval on the same run, checkpoint, episodes and seed");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }

  PolicyHandle policy;
  char error[512] = "";
  if (efflow_policy_open(bundle.c_str(), &policy.handle, error, sizeof error) != EFFLOW_OK) {
    throw UserError(error);
  }
  if (nfe > 0) policy.check(efflow_policy_set_nfe(policy.handle, nfe), "set_nfe");
  size_t input_count = 0, action_dim = 0;
  policy.check(efflow_policy_input_count(policy.handle, &input_count), "input_count");
  policy.check(efflow_policy_action_dim(policy.handle, &action_dim), "action_dim");
  std::vector<Input> inputs;
  bool with_images = false;
  for (size_t i = 0; i < input_count; ++i) {
    const char* name = nullptr;
    const int64_t* shape = nullptr;
    Input in{};
    size_t rank = 0;
    policy.check(efflow_policy_input(policy.handle, i, &name, &in.dtype, &rank, &shape, &in.count),
                 "input");
    in.name = name;
    with_images = with_images || in.dtype == EFFLOW_DTYPE_UINT8;
    inputs.push_back(in);
  }

  ConfigNode block = ConfigNode::map();
  block.set("type", ConfigNode::from_string(task_type));
  std::vector<double> action(action_dim);
  nlohmann::json episode_list = nlohmann::json::array();
  int64_t successes = 0;
  double best_rewards = 0;
  // One worker: the handle is one robot's policy, acting in one episode at a time.
  parallel_episodes(
      episodes, 1, [&] { return create_plugin<Task>(Registry::global(), block); },
      [&](Task& task, int64_t k) {
        // The seeds run_rollouts gives an evaluation episode.
        const uint64_t episode_seed = evaluation_episode_seed(seed, k);
        policy.check(efflow_policy_reset(policy.handle, episode_sampling_seed(episode_seed)),
                     "reset");
        task.reset(episode_seed, variant);
        const int steps_allowed = max_steps > 0 ? max_steps : task.horizon();
        int steps = 0;
        bool success = false;
        double best_reward = 0;
        while (steps < steps_allowed && !success) {
          const ObservationDict observation = task.observe(with_images);
          for (const Input& in : inputs) {
            const ObservationArray& value = observation.at(in.name);
            if (in.dtype == EFFLOW_DTYPE_UINT8) {
              policy.check(efflow_policy_set_input_u8(policy.handle, in.name.c_str(),
                                                      value.u8.data(), value.u8.size()),
                           "set_input_u8");
            } else {
              policy.check(efflow_policy_set_input_f32(policy.handle, in.name.c_str(),
                                                       value.f32.data(), value.f32.size()),
                           "set_input_f32");
            }
          }
          policy.check(efflow_policy_act(policy.handle, action.data(), action.size()), "act");
          task.step(action);
          ++steps;
          success = task.success();
          best_reward = std::max(best_reward, task.reward());
        }
        successes += success ? 1 : 0;
        best_rewards += best_reward;
        episode_list.push_back({{"seed", episode_seed}, {"success", success}, {"steps", steps}});
        std::cerr << "\rc_api_rollouts " << task_type << " " << variant << ": " << (k + 1) << "/"
                  << episodes << " episodes, " << successes << " successes" << std::flush;
      });
  std::cerr << std::endl;
  const nlohmann::json result = {
      {"bundle", bundle},
      {"task", task_type},
      {"variant", variant},
      {"episodes", episodes},
      {"success_rate", static_cast<double>(successes) / static_cast<double>(episodes)},
      {"score", best_rewards / static_cast<double>(episodes)},
      {"episode_outcomes", episode_list}};
  if (out_path.empty()) {
    std::cout << result.dump(2) << std::endl;
  } else {
    write_file_atomically(out_path, result.dump(2) + "\n");
  }
  return compare_path.empty() ? 0 : compare_with_eval(compare_path, result, nfe);
}

}  // namespace
}  // namespace efflow

int main(int argc, char** argv) {
  try {
    return efflow::run(argc, argv);
  } catch (const efflow::UserError& e) {
    std::cerr << "c_api_rollouts: error: " << e.what() << std::endl;
    return 2;
  } catch (const nlohmann::json::exception& e) {  // --compare: not an eval.json efflow wrote
    std::cerr << "c_api_rollouts: error: --compare: " << e.what() << std::endl;
    return 2;
  }
}
