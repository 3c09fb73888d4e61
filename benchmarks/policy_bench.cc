// Measurements of a trained policy of a simulated task (RUN_DIR from efflow train):
//   --equivariance: the policy on observations turned about z (a quarter turn, and 1.1 rad,
//     which C8 does not contain) with the prior noise turned alike, against the turned action
//     of the unturned input: relative error ||pi(g o, g x0) - g pi(o, x0)|| / ||pi(o, x0)||,
//     over the initial observations of --seeds evaluation episodes. Image policies: the images
//     of --scene-cameras (cameras fixed in the world) are those of the scene turned by
//     Task::reset's rotation, the others (the eye-in-hand view, which turns with a turned
//     robot) and the low-dim observations are turned exactly; "other_scene" is the same error
//     with the turned scene's images taken from another episode (seed + 1000), the scale of
//     an output that ignores the symmetry;
//   --cost: the train step (forward + backward + AdamW, batch --batch) and the m-candidate
//     decision of this policy and of the same config with another velocity field / encoder
//     (e.g. the plain UNet of the same per-slice dims), median ms over --repeats, with the
//     FLOPs the products executed (2 x multiply-adds, product_count.h) and their GFLOP/s;
//     --peak adds the SGEMM peak on 1 and 2 threads, the roofline's ceiling;
//   --conditioning: how much the field uses the observation: the objective's terms on training
//     windows with their own observations, and with the observations of other windows (same
//     actions, noise and times); equal data terms mean a field that ignores the observation;
//   --turn-in-place KEY: how much the policy reads an object's heading. KEY is a planar-points
//     observation (an object's keypoints); on training windows its points are turned about
//     their centroid by each of --angles (the object turns where it stands), and, for scale,
//     shifted by the same root-mean-square displacement instead (the object moves without
//     turning). Reported: the encoder's condition change and the sampled action chunk's change
//     (same prior noise) under each, and their ratio turn / shift. A policy that ignores the
//     heading has a ratio near 0 where one that reads it does not.
// Usage: build/benchmarks/policy_bench RUN_DIR [--checkpoint final] [--seeds 10]
//        [--angles 1.5707963,1.1] [--cost] [--compare KEY=VALUE ...] [--conditioning]
//        [--turn-in-place tblock_keypoints --angles 0.5,1.5707963]
#include <CLI/CLI.hpp>
#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>

#include "bench_timing.h"
#include "efflow/nn/adamw.h"
#include "efflow/registry/registry.h"
#include "efflow/sim/toy_task.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"
#include "efflow/tensor/product_count.h"
#include "efflow/tensor/threads.h"
#include "efflow/train/evaluate.h"
#include "efflow/train/experiment.h"
#include "efflow/train/rollout.h"
#include "efflow/train/trainer.h"

namespace efflow {
namespace {

namespace fs = std::filesystem;

bool has_images(const std::vector<ObservationFeature>& features) {
  return std::any_of(features.begin(), features.end(),
                     [](const ObservationFeature& f) { return f.image; });
}

TensorDict first_history(Task& task, const std::vector<ObservationFeature>& features, int64_t to,
                         uint64_t seed, const std::string& variant, double scene_rotation = 0.0) {
  task.reset(seed, variant, scene_rotation);
  const ObservationDict observation = task.observe(has_images(features));
  const ObservationDict* history[] = {&observation};
  return observation_history(history, features, to);
}

// o turned by `angle`: low-dim features by their layout; images of `scene_cameras` from
// `turned_scene` (the same episode rendered with its scene turned, or another one), the other
// images as they are.
TensorDict turned_history(const TensorDict& o, const TensorDict& turned_scene,
                          const std::vector<ObservationFeature>& features,
                          const std::vector<std::string>& scene_cameras, int64_t to, double angle) {
  TensorDict go;
  for (const ObservationFeature& f : features) {
    const Tensor& x = o.at(f.key);
    if (f.image) {
      const bool from_scene =
          std::find(scene_cameras.begin(), scene_cameras.end(), f.key) != scene_cameras.end();
      go[f.key] = from_scene ? turned_scene.at(f.key) : x;
    } else {
      const Tensor flat = reshape(x, {1, to, f.feature_size()});
      go[f.key] = reshape(rotate_planar(flat, f.layout, angle), x.shape());
    }
  }
  return go;
}

double norm(const Tensor& x) {
  double s = 0;
  for (double v : x.to_vector()) s += v * v;
  return std::sqrt(s);
}

using bench::median;

// The points of `x` [B, To, N, 2] moved as one rigid object at every step: turned by `angle`
// about their centroid, then shifted by `shift`. Returns the moved points and, through
// `rms_displacement`, how far a point moved on average (root mean square).
Tensor move_points(const Tensor& x, double angle, const Eigen::Vector2d& shift,
                   double* rms_displacement) {
  EFFLOW_CHECK(x.dim() == 4 && x.size(3) == 2) << "move_points: expected [B, To, N, 2]";
  std::vector<double> v = x.to_vector();
  const int64_t n = x.size(2), steps = x.size(0) * x.size(1);
  const Eigen::Rotation2Dd turn(angle);
  double squared = 0;
  for (int64_t s = 0; s < steps; ++s) {
    Eigen::Map<Eigen::Matrix<double, 2, Eigen::Dynamic>> points(v.data() + s * n * 2, 2, n);
    const Eigen::Vector2d centroid = points.rowwise().mean();
    for (int64_t i = 0; i < n; ++i) {
      const Eigen::Vector2d moved = centroid + turn * (points.col(i) - centroid) + shift;
      squared += (moved - points.col(i)).squaredNorm();
      points.col(i) = moved;
    }
  }
  *rms_displacement = std::sqrt(squared / (steps * n));
  const std::vector<float> moved(v.begin(), v.end());
  return Tensor::from_vector(x.shape(), std::span<const float>(moved));
}

struct Cost {
  double train_ms = 0, decision_ms = 0;
  int64_t parameters = 0;
  // Multiply-adds the engine's products executed in one train step and in one decision (the
  // same on every repeat: shapes do not change).
  int64_t train_multiply_adds = 0, decision_multiply_adds = 0;

  nlohmann::json to_json() const {
    auto gflops = [](int64_t multiply_adds, double ms) { return 2.0 * multiply_adds / (ms * 1e6); };
    return {{"train_ms", train_ms},
            {"decision_ms", decision_ms},
            {"parameters", parameters},
            {"train_gflop", 2.0 * train_multiply_adds / 1e9},
            {"train_gflops", gflops(train_multiply_adds, train_ms)},
            {"decision_gflop", 2.0 * decision_multiply_adds / 1e9},
            {"decision_gflops", gflops(decision_multiply_adds, decision_ms)}};
  }
};

Cost measure_cost(const Config& config, int64_t batch, int repeats, int nfe, int64_t candidates) {
  Experiment e = build_experiment(config, Registry::global(), 0);
  fit_normalizers(e);
  nn::AdamW optimizer(e.policy->network().named_parameters(), nn::AdamWOptions{});
  Rng rng(1);
  Cost cost;
  for (const Tensor& p : e.policy->network().parameters()) cost.parameters += p.numel();
  std::vector<double> train, decide;
  for (int r = 0; r < repeats + 1; ++r) {
    std::vector<int64_t> index(batch);
    for (int64_t& i : index) i = rng.uniform_int(0, e.data->size());
    const TrainingRows rows = e.data->rows(index);
    const int64_t m0 = executed_multiply_adds();
    const auto t0 = std::chrono::steady_clock::now();
    optimizer.zero_grad();
    e.policy->loss(rows.observations, rows.actions, rng).total.backward();
    optimizer.step();
    const auto t1 = std::chrono::steady_clock::now();
    const int64_t m1 = executed_multiply_adds();
    TensorDict one;
    for (const auto& [k, x] : rows.observations) one[k] = slice(x, 0, 0, 1);
    e.policy->sample(one, 1, nfe, candidates, rng);
    const auto t2 = std::chrono::steady_clock::now();
    cost.train_multiply_adds = m1 - m0;
    cost.decision_multiply_adds = executed_multiply_adds() - m1;
    if (r == 0) continue;  // warm-up
    train.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    decide.push_back(std::chrono::duration<double, std::milli>(t2 - t1).count());
  }
  cost.train_ms = median(train);
  cost.decision_ms = median(decide);
  return cost;
}

int run(int argc, char** argv) {
  CLI::App app("Equivariance and cost of a trained simulated-task policy");
  std::string run_dir, checkpoint = "final", turn_key;
  int seeds = 10, repeats = 10, nfe = 1, threads = 0;
  int64_t batch = 64, candidates = 5;
  std::vector<double> angles = {M_PI / 2, 1.1};
  bool equivariance = false, cost = false, fit = false, conditioning = false, peak = false;
  std::vector<std::string> compare;
  std::vector<std::string> scene_cameras = {"agentview_image", "birdview_image"};
  app.add_option("run_dir", run_dir, "Run directory")->required();
  app.add_option("--checkpoint", checkpoint, "best, final or latest");
  app.add_option("--seeds", seeds, "Episodes whose first observation is turned");
  app.add_option("--angles", angles, "Turns in radians")->delimiter(',');
  app.add_flag("--equivariance", equivariance, "Measure the equivariance error");
  app.add_option("--scene-cameras", scene_cameras,
                 "Image keys rendered from the turned scene (image policies; a key no image "
                 "has, e.g. none, leaves every image upright)")
      ->delimiter(',');
  app.add_flag("--cost", cost, "Measure train step and decision time");
  app.add_flag("--conditioning", conditioning,
               "Loss terms with the windows' own observations and with other windows'");
  app.add_option("--turn-in-place", turn_key,
                 "Planar-points observation to turn about its centroid (--angles)");
  app.add_flag("--fit", fit, "Error of the predicted actions on training windows (raw units)");
  app.add_option("--compare", compare, "Overrides of a second config for --cost");
  app.add_option("--batch", batch, "Train-step batch for --cost");
  app.add_option("--repeats", repeats, "Timed repeats for --cost");
  app.add_option("--nfe", nfe, "Sampling steps");
  app.add_option("--candidates", candidates, "Candidates per decision for --cost");
  app.add_flag("--peak", peak, "With --cost: the SGEMM peak on 1 and 2 threads (roofline)");
  app.add_option("--threads", threads, "Threads (0: EFFLOW_NUM_THREADS / all)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (threads > 0) set_num_threads(threads);
  const Registry& registry = Registry::global();
  const Config config = Config::load(run_config_path(run_dir));
  validate_experiment(config, registry);
  nlohmann::json out = {{"run_dir", run_dir}};
  // The run's experiment with the checkpoint's weights (each measurement builds its own).
  auto trained_experiment = [&] {
    Experiment e = build_experiment(config, registry, 0);
    load_policy_weights(run_checkpoint_path(run_dir, checkpoint), config, registry,
                        e.policy->network());
    return e;
  };
  if (equivariance) {
    Experiment e = trained_experiment();
    const Policy& policy = *e.policy;
    const std::vector<ObservationFeature> features = e.data->observation_features();
    const std::shared_ptr<Task> task = make_sim_task(config, registry);
    const PolicyShapes& shapes = policy.shapes();
    const bool images = has_images(features);
    const int64_t to = shapes.obs_horizon;
    auto mean_of = [](const std::vector<double>& v) {
      double m = 0;
      for (double x : v) m += x / v.size();
      return m;
    };
    for (double angle : angles) {
      std::vector<double> errors, other_errors;
      for (int s = 0; s < seeds; ++s) {
        const uint64_t seed = kEvalSeedBase + static_cast<uint64_t>(s);
        const TensorDict o = first_history(*task, features, to, seed, e.variant);
        // Only image policies need the scenes rendered turned; turned_history reads nothing
        // else from them.
        auto turned_scene = [&](uint64_t scene_seed) {
          return images ? first_history(*task, features, to, scene_seed, e.variant, angle) : o;
        };
        const TensorDict go =
            turned_history(o, turned_scene(seed), features, scene_cameras, to, angle);
        const TensorDict other = images ? turned_history(o, turned_scene(seed + 1000), features,
                                                         scene_cameras, to, angle)
                                        : TensorDict{};
        Rng noise_rng(100 + s);
        const Tensor x0 = Tensor::randn({1, shapes.horizon, shapes.action_dim}, noise_rng);
        const Tensor gx0 = rotate_planar(x0, shapes.action_layout, angle);
        Rng rng(7);
        const Tensor a = policy.sample_from_noise(o, x0, nfe, rng);
        const Tensor expected = rotate_planar(a, shapes.action_layout, angle);
        errors.push_back(norm(policy.sample_from_noise(go, gx0, nfe, rng) - expected) / norm(a));
        if (images) {
          other_errors.push_back(norm(policy.sample_from_noise(other, gx0, nfe, rng) - expected) /
                                 norm(a));
        }
      }
      nlohmann::json row = {
          {"angle_rad", angle},
          {"relative_error_mean", mean_of(errors)},
          {"relative_error_max", *std::max_element(errors.begin(), errors.end())}};
      if (images) {
        row["scene_cameras"] = scene_cameras;
        row["other_scene_error_mean"] = mean_of(other_errors);
      }
      out["equivariance"].push_back(row);
    }
  }
  if (fit) {
    // How far the policy's samples are from the demonstrations' actions on training windows:
    // mean |error| of position (m), rotation rows and gripper over the executed steps [1, 9).
    Experiment e = trained_experiment();
    Rng rng(3);
    std::vector<int64_t> index;
    for (int i = 0; i < 64; ++i) index.push_back(rng.uniform_int(0, e.data->size()));
    const TrainingRows rows = e.data->rows(index);
    const Tensor pred = e.policy->sample(rows.observations, 64, nfe, 1, rng);  // [64, 1, Tp, 10]
    const std::vector<double> p = pred.to_vector(), t = rows.actions.to_vector();
    const int64_t tp = e.policy->shapes().horizon;
    double pos = 0, rot = 0, grip = 0, pos0 = 0;
    int64_t n = 0;
    for (int64_t b = 0; b < 64; ++b) {
      for (int64_t j = 1; j < 9; ++j, ++n) {
        const int64_t o = (b * tp + j) * 10;
        for (int d = 0; d < 3; ++d) pos += std::abs(p[o + d] - t[o + d]) / 3;
        for (int d = 3; d < 9; ++d) rot += std::abs(p[o + d] - t[o + d]) / 6;
        grip += std::abs(p[o + 9] - t[o + 9]);
        // The error of "stay where the first predicted step is": the scale of the motion.
        const int64_t o1 = (b * tp + 1) * 10;
        for (int d = 0; d < 3; ++d) pos0 += std::abs(t[o1 + d] - t[o + d]) / 3;
      }
    }
    out["fit"] = {{"position_m", pos / n},
                  {"rotation", rot / n},
                  {"gripper", grip / n},
                  {"position_motion_m", pos0 / n}};
  }
  if (conditioning) {
    // 16 batches of 64 windows; each batch's loss with its own observations and with those of
    // another batch, under the same noise and times (equal Rng seeds).
    Experiment e = trained_experiment();
    NoGradGuard no_grad;
    Rng pick(5);
    std::map<std::string, double> own, other;
    const int kBatches = 16;
    for (int k = 0; k < kBatches; ++k) {
      std::vector<int64_t> index(64), shuffled(64);
      for (int64_t& i : index) i = pick.uniform_int(0, e.data->size());
      for (int64_t& i : shuffled) i = pick.uniform_int(0, e.data->size());
      const TrainingRows rows = e.data->rows(index), others = e.data->rows(shuffled);
      Rng noise_a(100 + k), noise_b(100 + k);
      const LossTerms a = e.policy->loss(rows.observations, rows.actions, noise_a);
      const LossTerms b = e.policy->loss(others.observations, rows.actions, noise_b);
      for (const auto& [name, term] : a.terms) own[name] += term.item() / kBatches;
      for (const auto& [name, term] : b.terms) other[name] += term.item() / kBatches;
    }
    out["conditioning"] = {{"own_observations", own}, {"other_observations", other}};
  }
  if (!turn_key.empty()) {
    Experiment e = trained_experiment();
    const Policy& policy = *e.policy;
    const std::vector<ObservationFeature> features = e.data->observation_features();
    const auto feature =
        std::find_if(features.begin(), features.end(),
                     [&](const ObservationFeature& f) { return f.key == turn_key; });
    if (feature == features.end() || feature->symmetry != ObservationSymmetry::kPlanarPoints) {
      throw UserError("--turn-in-place: '" + turn_key +
                      "' is not a planar-points observation of this policy");
    }
    NoGradGuard no_grad;
    Rng pick(11);
    std::vector<int64_t> index(64);
    for (int64_t& i : index) i = pick.uniform_int(0, e.data->size());
    const TrainingRows rows = e.data->rows(index);
    const PolicyShapes& shapes = policy.shapes();
    Rng noise_rng(13);
    const Tensor x0 = Tensor::randn({64, shapes.horizon, shapes.action_dim}, noise_rng);
    // Per window: the change of the condition and of the action chunk, against the unmoved one.
    auto changes = [&](const TensorDict& observations) {
      Rng rng(7);
      return std::make_pair(policy.condition(observations),
                            policy.sample_from_noise(observations, x0, nfe, rng));
    };
    const auto [c, a] = changes(rows.observations);
    auto mean_row_distance = [](const Tensor& p, const Tensor& q) {
      const std::vector<double> u = p.to_vector(), w = q.to_vector();
      const int64_t b = p.size(0), per = static_cast<int64_t>(u.size()) / b;
      double sum = 0;
      for (int64_t r = 0; r < b; ++r) {
        double s = 0;
        for (int64_t k = r * per; k < (r + 1) * per; ++k) s += (u[k] - w[k]) * (u[k] - w[k]);
        sum += std::sqrt(s) / b;
      }
      return sum;
    };
    const double c_scale = mean_row_distance(c, Tensor::zeros(c.shape()));
    const double a_scale = mean_row_distance(a, Tensor::zeros(a.shape()));
    for (double angle : angles) {
      double displacement = 0, unused = 0;
      TensorDict turned = rows.observations, shifted = rows.observations;
      turned[turn_key] = move_points(rows.observations.at(turn_key), angle, {0, 0}, &displacement);
      // The same displacement as a shift, in a direction fixed per angle.
      const Eigen::Vector2d shift =
          displacement * Eigen::Vector2d(std::cos(3 * angle), std::sin(3 * angle));
      shifted[turn_key] = move_points(rows.observations.at(turn_key), 0, shift, &unused);
      const auto [ct, at] = changes(turned);
      const auto [cs, as] = changes(shifted);
      const double dct = mean_row_distance(ct, c), dcs = mean_row_distance(cs, c);
      const double dat = mean_row_distance(at, a), das = mean_row_distance(as, a);
      out["turn_in_place"].push_back({{"key", turn_key},
                                      {"angle_rad", angle},
                                      {"rms_displacement", displacement},
                                      {"condition_change_turn", dct / c_scale},
                                      {"condition_change_shift", dcs / c_scale},
                                      {"condition_turn_over_shift", dct / dcs},
                                      {"action_change_turn_raw", dat},
                                      {"action_change_shift_raw", das},
                                      {"action_turn_over_shift", dat / das}});
    }
    out["turn_in_place_scale"] = {
        {"windows", 64}, {"nfe", nfe}, {"condition_norm", c_scale}, {"action_norm_raw", a_scale}};
  }
  if (cost) {
    const Cost own = measure_cost(config, batch, repeats, nfe, candidates);
    out["cost"] = own.to_json();
    out["cost"]["batch"] = batch;
    out["cost"]["candidates"] = candidates;
    out["cost"]["threads"] = num_threads();
    if (!compare.empty()) {
      const Config other = Config::load(run_config_path(run_dir), compare);
      validate_experiment(other, registry);
      out["compare"] = measure_cost(other, batch, repeats, nfe, candidates).to_json();
      out["compare"]["overrides"] = compare;
    }
    if (peak) {
      // The machine's ceiling for the same kind of work: a large float32 product through the
      // engine's matmul, on one thread and on two.
      const int threads_before = num_threads();
      for (int t : {1, 2})
        out["sgemm_peak_gflops"][std::to_string(t)] = bench::sgemm_peak_gflops(t);
      set_num_threads(threads_before);
    }
  }
  std::cout << out.dump(2) << std::endl;
  return 0;
}

}  // namespace
}  // namespace efflow

int main(int argc, char** argv) {
  try {
    return efflow::run(argc, argv);
  } catch (const efflow::UserError& e) {
    std::cerr << "policy_bench: error: " << e.what() << std::endl;
    return 2;
  }
}
