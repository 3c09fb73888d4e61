// `efflow eval RUN_DIR [flags]`: measures a trained run and writes RUN_DIR/evals/<checkpoint>_
// <nfes>_<episodes or samples>.json (one file per kind of evaluation) and RUN_DIR/eval.json (a
// copy of the latest).
//   toy tasks:       --nfe 1,2,5,10 --samples N --projections P --raw-weights
//   simulated tasks: --checkpoint best|final|latest --episodes N --nfe 1,3,5 --seed S
//                    --workers N --video DIR --videos N --video-size PIXELS
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>

#include "command.h"
#include "efflow/train/evaluate.h"
#include "efflow/train/trainer.h"

namespace efflow::app {
namespace {

// Flags left unset keep the run's eval: section (config.yaml).
struct EvalArgs {
  std::string run_dir;
  std::vector<int> nfe;
  int64_t samples = 0;
  int projections = 0;
  bool raw_weights = false;
  std::string checkpoint = "final";
  int64_t episodes = 0;
  int64_t seed = -1;
  int workers = 0;
  std::string video_dir;
  int video_size = 0;
  int videos = 0;
  std::string sampler;
  // The flags that apply to one kind of run only, with the kind: given for the other kind
  // they are refused, not ignored.
  std::vector<CLI::Option*> toy_only, simulated_only;
};

// UserError naming the first flag given that does not apply to this kind of run.
void check_flags_apply(const EvalArgs& args, bool toy) {
  const std::vector<CLI::Option*>& wrong = toy ? args.simulated_only : args.toy_only;
  const std::vector<CLI::Option*>& right = toy ? args.toy_only : args.simulated_only;
  for (const CLI::Option* option : wrong) {
    if (option->count() == 0) continue;
    std::string flags = "--nfe";
    for (const CLI::Option* o : right) flags += ", " + o->get_name();
    throw UserError(option->get_name() + ": applies to " +
                    (toy ? "runs of a simulated task" : "toy runs") + "; " + args.run_dir +
                    " is a " + (toy ? "toy" : "simulated-task") + " run (its flags: " + flags +
                    ")");
  }
}

bool is_toy_run(const std::string& run_dir) {
  const std::string path = run_config_path(run_dir);
  if (!std::filesystem::exists(path)) {
    throw UserError(run_dir + ": not a run directory (no config.yaml)");
  }
  return is_toy_experiment(Config::load(path), Registry::global());
}

void run_eval(const EvalArgs& args) {
  const bool toy = is_toy_run(args.run_dir);
  check_flags_apply(args, toy);
  if (!toy) {
    SimEvalOverrides o;
    o.checkpoint = args.checkpoint;
    o.episodes = args.episodes;
    o.nfe = args.nfe;
    o.sampler = args.sampler;
    if (args.seed >= 0) o.seed = static_cast<uint64_t>(args.seed);
    o.workers = args.workers;
    o.video_dir = args.video_dir;
    if (args.video_size > 0) {
      if (args.video_dir.empty()) throw UserError("--video-size: given without --video DIR");
      o.video_size = args.video_size;
    }
    if (args.videos > 0) {
      if (args.video_dir.empty()) throw UserError("--videos: given without --video DIR");
      o.videos = args.videos;
    }
    // SIGINT and SIGTERM stop the episodes: nothing is written (the videos are published only
    // when complete) and the exit status is 130, as train's and collect's.
    o.stop = catch_stop_signals();
    std::string text;
    try {
      text = evaluate_sim_run(args.run_dir, Registry::global(), o);
    } catch (const RolloutsStopped&) {
      std::cerr << "efflow eval: stopped by a signal; " << args.run_dir
                << "/eval.json, evals/ and the videos were not written\n";
      set_exit_code(130);
      return;
    }
    std::cout << text << std::endl;
    const nlohmann::json j = nlohmann::json::parse(text);
    for (const auto& r : j["results"]) {
      std::fprintf(stderr,
                   "%s %s, %s, %s NFE %d: success %.2f (score %.2f) over %d episodes, %.1f ms "
                   "per decision (median; p99 %.1f)\n",
                   j["task"].get<std::string>().c_str(), j["variant"].get<std::string>().c_str(),
                   j["objective"].get<std::string>().c_str(),
                   r["sampler"].get<std::string>().c_str(), r["nfe"].get<int>(),
                   r["success_rate"].get<double>(), r["score"].get<double>(),
                   j["episodes"].get<int>(), r["decision_ms_median"].get<double>(),
                   r["decision_ms_p99"].get<double>());
    }
    return;
  }
  ToyEvalOptions options = toy_eval_options(args.run_dir);
  if (!args.nfe.empty()) options.nfe = args.nfe;
  if (args.samples > 0) options.samples = args.samples;
  if (args.projections > 0) options.projections = args.projections;
  if (args.raw_weights) options.use_ema = false;
  const ToyEvalResult result = evaluate_toy_run(args.run_dir, Registry::global(), options);
  std::cout << toy_eval_json(result) << std::endl;
}

void setup_eval(CLI::App& parent) {
  auto args = std::make_shared<EvalArgs>();
  CLI::App* cmd = parent.add_subcommand(
      "eval",
      "Evaluate a trained run; writes RUN_DIR/evals/<checkpoint>_<nfes>_<size>.json and "
      "RUN_DIR/eval.json (the latest)");
  cmd->add_option("run_dir", args->run_dir, "Run directory printed by efflow train")->required();
  add_int_list_option(cmd, "--nfe", args->nfe, "Numbers of function evaluations", 1, kMaxNfe);
  args->toy_only = {add_int_option(cmd, "--samples", args->samples,
                                   "Toy: samples per NFE (>= 4000 for the report)", 1, kMaxSamples),
                    add_int_option(cmd, "--projections", args->projections,
                                   "Toy: sliced Wasserstein directions", 1, kMaxProjections),
                    cmd->add_flag("--raw-weights", args->raw_weights,
                                  "Toy: use the trained weights, not the EMA")};
  args->simulated_only = {
      cmd->add_option("--sampler", args->sampler,
                      "Simulated: sample with this sampler type (e.g. ddim) instead of the run's"),
      cmd->add_option("--checkpoint", args->checkpoint, "Simulated: best, final or latest"),
      add_int_option(cmd, "--episodes", args->episodes, "Simulated: episodes per NFE", 1,
                     kMaxEpisodes),
      add_int_option(cmd, "--seed", args->seed,
                     "Simulated: evaluation seed (episode seeds follow it)", 0, kMaxSeed),
      add_int_option(cmd, "--workers", args->workers, "Simulated: episode worker threads", 1,
                     kMaxWorkers),
      cmd->add_option("--video", args->video_dir,
                      "Simulated: MP4s of the first episodes of every NFE here "
                      "(<nfe>_episode<k>_<success|failure>.mp4)"),
      add_int_option(cmd, "--video-size", args->video_size,
                     "Simulated: pixels per camera view in the videos (default 160)", 1,
                     kMaxImageSize),
      add_int_option(cmd, "--videos", args->videos,
                     "Simulated: how many of the first episodes of every NFE get a video "
                     "(default 3)",
                     1, kMaxEpisodes)};
  cmd->callback([args] { run_eval(*args); });
}

}  // namespace
EFFLOW_COMMAND(setup_eval);
}  // namespace efflow::app
