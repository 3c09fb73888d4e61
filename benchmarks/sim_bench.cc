// Speed of the Bullet manipulation suite, and its scripted experts' success rates.
//   sim_bench                         Google Benchmark: control steps per second (physics +
//                                     IK + expert, no rendering), IK solve time, render fps
//   sim_bench --expert-rates 200 [--tasks lift,stack] [--workers 2]
//                                     success of every task's expert over N episodes per
//                                     variant (episode seeds as `efflow collect --seed 0`),
//                                     printed as a markdown table with the reset seeds of
//                                     failed episodes (replay one with record_expert_episode)
//   sim_bench --symmetry-replay 50 [--tasks push_t,stack] [--workers 2]
//                                     do the dynamics turn with the scene? Each D1 expert
//                                     episode is replayed open loop in its own scene and in the
//                                     scene turned about the world's vertical axis (pi/2 and 1.1
//                                     rad) with its actions turned the same way; a symmetric task
//                                     succeeds as often turned as not
//   sim_bench --expert-symmetry 30 [--tasks push_t] [--workers 2]
//                                     does the expert act the same turned? Each D1 episode's
//                                     expert runs closed loop in its own scene and in the scene
//                                     turned (pi/2, 1.1 rad), with the same seed; its first
//                                     actions in the turned scene are compared with the turned
//                                     actions of the unturned one (tool position, mm). An
//                                     expert that plans in the scene's frame gives the same
//                                     pushes turned; one that depends on the world's frame (the
//                                     arm's reach, a world-aligned choice) does not. Meaningful
//                                     where the tool's start turns with the scene (push_t); lift
//                                     and stack start from the arm's home pose, which stays
#include <benchmark/benchmark.h>

#include <CLI/CLI.hpp>
#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <mutex>
#include <numeric>

#include "bench_timing.h"
#include "efflow/registry/registry.h"
#include "efflow/sim/ik.h"
#include "efflow/sim/staged_expert.h"
#include "efflow/sim/tabletop_task.h"
#include "efflow/train/collect.h"
#include "efflow/train/rollout.h"

namespace {

using namespace efflow;

const std::vector<std::string> kTasks = {"lift",   "stack",      "stack_three",
                                         "square", "pick_place", "push_t"};

std::shared_ptr<Task> make_task(const std::string& name) {
  return Registry::global().create<Task>(name, std::map<std::string, ParamValue>{}, "--tasks");
}

// Control steps (20 Hz: 12 physics steps at 240 Hz, one IK solve) driven by the expert.
void BM_ControlStep(benchmark::State& state, const std::string& task_name) {
  std::shared_ptr<Task> task = make_task(task_name);
  uint64_t seed = 0;
  task->reset(seed, "D0", 0.0);
  std::unique_ptr<Expert> expert = task->make_expert(seed);
  int t = 0;
  for (auto _ : state) {
    task->step(expert->act(*task));
    if (++t >= task->horizon() || task->success()) {
      state.PauseTiming();
      task->reset(++seed, "D0", 0.0);
      expert = task->make_expert(seed);
      t = 0;
      state.ResumeTiming();
    }
  }
  state.SetItemsProcessed(state.iterations());
}

// Warm-started IK along a path (as the controller uses it): median reported as a counter.
void BM_IkSolve(benchmark::State& state) {
  const sim::PandaModel& model = sim::PandaModel::standard();
  sim::PandaIk ik(model);
  sim::Vector7d q = model.q_rest;
  std::vector<double> ms;
  int i = 0;
  for (auto _ : state) {
    const double a = 0.05 * i++;
    const Eigen::Isometry3d target = sim::top_down_pose(
        Eigen::Vector3d(0.5 + 0.15 * std::cos(a), 0.2 * std::sin(a), 0.1 + 0.05 * std::sin(2 * a)),
        0.3 * std::sin(a));
    const auto start = std::chrono::steady_clock::now();
    const sim::IkResult r = ik.solve(target, q);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
                     .count());
    q = r.q;
    benchmark::DoNotOptimize(r);
  }
  std::sort(ms.begin(), ms.end());
  state.counters["median_ms"] = ms.empty() ? 0 : ms[ms.size() / 2];
  state.counters["p99_ms"] = ms.empty() ? 0 : ms[ms.size() * 99 / 100];
}

void BM_Render(benchmark::State& state, const std::string& camera) {
  std::shared_ptr<Task> task = make_task("stack");
  task->reset(0, "D0", 0.0);
  const int size = static_cast<int>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(task->render(camera, size, size));
  state.SetItemsProcessed(state.iterations());
}

int expert_rates(int episodes, const std::vector<std::string>& tasks, int workers) {
  // Every name is checked before the table starts, so a typo costs no episodes.
  for (const std::string& name : tasks) make_task(name);
  std::printf(
      "| task | variant | expert success | episodes | mean steps (successes) | s | failed seeds "
      "|\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  for (const std::string& name : tasks) {
    std::shared_ptr<Task> probe = make_task(name);
    for (const std::string& variant : probe->variants()) {
      std::atomic<int> ok{0};
      std::atomic<long> steps{0};
      std::mutex failed_mutex;
      std::vector<int> failed;  // reset seeds of failed episodes, to look at them
      const auto start = std::chrono::steady_clock::now();
      parallel_episodes(
          episodes, workers, [&] { return make_task(name); },
          [&](Task& task, int64_t k) {
            bool success = false;
            const data::Demo demo = record_expert_episode(
                task, variant, /*seed=*/static_cast<uint64_t>(k), false, &success);
            if (success) {
              ++ok;
              steps += demo.size();
            } else {
              std::lock_guard<std::mutex> lock(failed_mutex);
              failed.push_back(static_cast<int>(k));
            }
          });
      const double s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      std::sort(failed.begin(), failed.end());
      std::string seeds;
      for (size_t f = 0; f < failed.size() && f < 10; ++f)
        seeds += (f ? ", " : "") + std::to_string(failed[f]);
      if (failed.size() > 10) seeds += ", ...";
      std::printf("| %s | %s | %.1f%% (%d/%d) | %d | %.0f | %.0f | %s |\n", name.c_str(),
                  variant.c_str(), 100.0 * ok / episodes, ok.load(), episodes, episodes,
                  ok ? static_cast<double>(steps) / ok : 0.0, s, seeds.c_str());
      std::fflush(stdout);
    }
  }
  return 0;
}

// The action [x, y, z, axis-angle, gripper] turned by `angle` about the world's vertical axis:
// the tool position rotated, the tool orientation pre-multiplied, the gripper kept.
std::vector<double> turned_action(const std::vector<double>& a, double angle) {
  const Eigen::Matrix3d turn =
      Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d p = turn * Eigen::Vector3d(a[0], a[1], a[2]);
  const Eigen::Vector3d axis_angle(a[3], a[4], a[5]);
  const double theta = axis_angle.norm();
  const Eigen::Matrix3d r = theta > 0
                                ? Eigen::AngleAxisd(theta, axis_angle / theta).toRotationMatrix()
                                : Eigen::Matrix3d::Identity();
  const Eigen::AngleAxisd out(turn * r);
  const Eigen::Vector3d v = out.axis() * out.angle();
  return {p[0], p[1], p[2], v[0], v[1], v[2], a[6]};
}

int symmetry_replay(int episodes, const std::vector<std::string>& tasks, int workers) {
  for (const std::string& name : tasks) make_task(name);
  const std::vector<double> angles = {0.0, M_PI / 2, 1.1};
  std::printf(
      "| task | scene turned by (rad) | expert episodes | turned start out of reach | "
      "replay succeeds (of those in reach) | goal errors at the end (median) |\n");
  std::printf("|---|---|---|---|---|---|\n");
  for (const std::string& name : tasks) {
    struct Outcome {
      bool recorded = false;
      // Per angle: the turned start was within the arm's reach, the replay succeeded (at any
      // step), the goal errors at its end.
      std::vector<bool> reached, success;
      std::vector<std::vector<std::pair<std::string, double>>> errors;
    };
    std::vector<Outcome> outcomes(episodes);
    parallel_episodes(
        episodes, workers, [&] { return make_task(name); },
        [&](Task& task, int64_t k) {
          bool ok = false;
          const data::Demo demo =
              record_expert_episode(task, "D1", static_cast<uint64_t>(k), false, &ok);
          Outcome& o = outcomes[k];
          if (!ok) return;
          o.recorded = true;
          for (const double angle : angles) {
            // The robot is not turned with the scene, so a turned start can lie outside its
            // reach; the reset then finds no IK solution and throws.
            try {
              task.reset(static_cast<uint64_t>(k), "D1", angle);
            } catch (const std::exception&) {
              o.reached.push_back(false);
              o.success.push_back(false);
              o.errors.emplace_back();
              continue;
            }
            o.reached.push_back(true);
            bool succeeded = false;
            for (const std::vector<double>& a : demo.actions) {
              task.step(turned_action(a, angle));
              succeeded = succeeded || task.success();
            }
            o.success.push_back(succeeded);
            o.errors.push_back(task.goal_errors());
          }
        });
    for (size_t i = 0; i < angles.size(); ++i) {
      int recorded = 0, unreachable = 0, ok = 0;
      std::map<std::string, std::vector<double>> errors;
      for (const Outcome& o : outcomes) {
        if (!o.recorded) continue;
        ++recorded;
        if (!o.reached[i]) {
          ++unreachable;
          continue;
        }
        ok += o.success[i];
        for (const auto& [measure, value] : o.errors[i]) errors[measure].push_back(value);
      }
      std::string medians;
      for (auto& [measure, values] : errors) {
        std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
        char median[64];
        std::snprintf(median, sizeof(median), "%s %.1f", measure.c_str(),
                      values[values.size() / 2]);
        medians += (medians.empty() ? "" : ", ") + std::string(median);
      }
      const int reached = recorded - unreachable;
      std::printf("| %s | %.4f | %d | %d | %.1f%% (%d/%d) | %s |\n", name.c_str(), angles[i],
                  recorded, unreachable, reached ? 100.0 * ok / reached : 0.0, ok, reached,
                  medians.empty() ? "-" : medians.c_str());
      std::fflush(stdout);
    }
  }
  return 0;
}

int expert_symmetry(int episodes, const std::vector<std::string>& tasks, int workers) {
  for (const std::string& name : tasks) make_task(name);
  const std::vector<double> angles = {M_PI / 2, 1.1};
  // The first decisions: 40 control steps (2 s at 20 Hz), before the two episodes can drift
  // apart by the dynamics' own asymmetry (a few mm over a whole episode, symmetry replay).
  const size_t kSteps = 40;
  std::printf(
      "| task | scene turned by (rad) | episode pairs | tool position apart over the first %zu "
      "steps, median of episode medians (mm) | at step 10 (median, mm) | pairs within 5 mm at "
      "step 10 | first step more than 5 mm apart (median) | episode length, unturned / turned "
      "(median) |\n",
      kSteps);
  std::printf("|---|---|---|---|---|---|---|---|\n");
  for (const std::string& name : tasks) {
    struct Pair {
      bool recorded = false;
      double apart_mm = 0, apart_at_10_mm = 0, length = 0, turned_length = 0;
      size_t first_apart_step = 0;  // the first step more than 5 mm apart (or the shorter length)
    };
    for (const double angle : angles) {
      std::vector<Pair> pairs(episodes);
      parallel_episodes(
          episodes, workers, [&] { return make_task(name); },
          [&](Task& task, int64_t k) {
            bool ok = false, turned_ok = false;
            const data::Demo demo =
                record_expert_episode(task, "D1", static_cast<uint64_t>(k), false, &ok);
            data::Demo turned;
            try {  // a turned start can lie outside the arm's reach (symmetry replay)
              turned = record_expert_episode(task, "D1", static_cast<uint64_t>(k), false,
                                             &turned_ok, angle);
            } catch (const std::exception&) {
              return;
            }
            if (!ok || !turned_ok) return;
            const size_t common = std::min(demo.actions.size(), turned.actions.size());
            const size_t n = std::min(kSteps, common);
            if (n <= 10) return;
            std::vector<double> apart;
            Pair& p = pairs[k];
            p.first_apart_step = common;
            for (size_t j = 0; j < common; ++j) {
              const std::vector<double> expected = turned_action(demo.actions[j], angle);
              const std::vector<double>& got = turned.actions[j];
              const double mm = 1000.0 * std::sqrt(std::pow(got[0] - expected[0], 2) +
                                                   std::pow(got[1] - expected[1], 2) +
                                                   std::pow(got[2] - expected[2], 2));
              if (j < n) apart.push_back(mm);
              if (mm > 5.0 && p.first_apart_step == common) p.first_apart_step = j;
            }
            p.recorded = true;
            p.apart_mm = bench::median(apart);
            p.apart_at_10_mm = apart[10];
            p.length = static_cast<double>(demo.actions.size());
            p.turned_length = static_cast<double>(turned.actions.size());
          });
      std::vector<double> apart, at_10, first_apart, lengths, turned_lengths;
      int within = 0;
      for (const Pair& p : pairs) {
        if (!p.recorded) continue;
        apart.push_back(p.apart_mm);
        at_10.push_back(p.apart_at_10_mm);
        first_apart.push_back(static_cast<double>(p.first_apart_step));
        within += p.apart_at_10_mm <= 5.0;
        lengths.push_back(p.length);
        turned_lengths.push_back(p.turned_length);
      }
      std::printf("| %s | %.4f | %zu | %.1f | %.1f | %d of %zu | %.0f | %.0f / %.0f |\n",
                  name.c_str(), angle, apart.size(), bench::median(apart), bench::median(at_10),
                  within, apart.size(), bench::median(first_apart), bench::median(lengths),
                  bench::median(turned_lengths));
      std::fflush(stdout);
    }
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Speed of the Bullet task suite (Google Benchmark), or its experts' success rates"};
  int rates = 0, replays = 0, symmetry = 0, workers = 1;
  std::vector<std::string> tasks = kTasks;
  app.add_option("--expert-rates", rates,
                 "Episodes per task and variant: print expert success instead of timing")
      ->check(CLI::Range(1, 1000000));
  app.add_option("--symmetry-replay", replays,
                 "D1 expert episodes per task to replay in turned scenes with turned actions")
      ->check(CLI::Range(1, 100000));
  app.add_option("--expert-symmetry", symmetry,
                 "D1 episodes per task whose expert runs in its scene and in the turned scene")
      ->check(CLI::Range(1, 100000));
  app.add_option("--tasks", tasks,
                 "Comma-separated tasks for --expert-rates, --symmetry-replay or --expert-symmetry")
      ->delimiter(',')
      ->default_str("all");
  app.add_option("--workers", workers, "Parallel episodes for the modes above")
      ->check(CLI::Range(1, 1024));
  // Google Benchmark's own --benchmark_* flags go through to it; anything else is an error.
  app.allow_extras();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);
    std::fprintf(stderr, "sim_bench: error: %s (see sim_bench --help)\n", e.what());
    return 2;
  }
  std::vector<std::string> extras = app.remaining();
  for (const std::string& flag : extras) {
    if (flag.rfind("--benchmark_", 0) != 0) {
      std::fprintf(stderr, "sim_bench: error: unknown argument '%s' (see sim_bench --help)\n",
                   flag.c_str());
      return 2;
    }
  }
  try {
    if (rates > 0) return expert_rates(rates, tasks, workers);
    if (replays > 0) return symmetry_replay(replays, tasks, workers);
    if (symmetry > 0) return expert_symmetry(symmetry, tasks, workers);
  } catch (const UserError& e) {
    std::fprintf(stderr, "sim_bench: error: %s\n", e.what());
    return 2;
  }
  for (const std::string& t : kTasks)
    benchmark::RegisterBenchmark(("BM_ControlStep/" + t).c_str(), BM_ControlStep, t)
        ->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("BM_IkSolve", BM_IkSolve)->Unit(benchmark::kMicrosecond);
  for (const char* camera : {"agentview", "robot0_eye_in_hand", "birdview"})
    benchmark::RegisterBenchmark((std::string("BM_Render/") + camera).c_str(), BM_Render,
                                 std::string(camera))
        ->Arg(84)
        ->Unit(benchmark::kMicrosecond);
  std::vector<char*> bench_argv = {argv[0]};
  for (std::string& flag : extras) bench_argv.push_back(flag.data());
  int bench_argc = static_cast<int>(bench_argv.size());
  benchmark::Initialize(&bench_argc, bench_argv.data());
  // A --benchmark_ flag Google Benchmark does not know (a typo) is left in bench_argv.
  if (benchmark::ReportUnrecognizedArguments(bench_argc, bench_argv.data())) return 2;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
