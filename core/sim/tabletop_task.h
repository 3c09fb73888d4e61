// TabletopTask: what the Bullet manipulation tasks share. A table whose top centre is the
// world origin (z up), the Panda beside it, a task-specific set of bodies, the 7-D absolute
// pose action through the IK controller at 20 Hz, robomimic observations, the three cameras,
// the flat simulator state, and a scene rotation about the vertical axis through the origin.
//
// A task plugin derives from it and provides its bodies, how their initial poses are drawn
// per variant, its success test and its scripted expert (see expert.h).
// Depends on: world.h, panda.h, controller.h, renderer.h, task.h.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "efflow/base/params.h"
#include "efflow/sim/controller.h"
#include "efflow/sim/renderer.h"
#include "efflow/sim/task.h"
#include "efflow/sim/world.h"
#include "efflow/tensor/tensor.h"

namespace efflow::sim {

struct BodySpec {
  std::string name;
  std::vector<BodyPart> parts;
  double mass_kg = 0;  // 0: static fixture (still placed per episode and rotated)
  RenderLayer layer = RenderLayer::kObject;
  double friction = 1.0;
  bool observed = true;  // <name>_pos and <name>_quat in the observations
};

// Which grasps a scripted expert takes. kBoth (the default, and every dataset collected before
// the option existed): one of the two grasp yaws nearest the rest yaw at random, so an object
// symmetric under 90 degrees gives bimodal demonstrations. kSingle: always the nearest (the
// random draw is still made, so every other choice of an episode stays the same), which
// separates a policy's mode averaging from its accuracy (benchmarks/results/one_step.md).
enum class ExpertModes { kBoth, kSingle };
// The `expert_modes` task parameter ('both' | 'single') of the tasks whose expert grasps with
// pick_stages, declared once so that each documents and validates it the same way.
EFFLOW_EXPORT ParamSpec expert_modes_param_spec();
EFFLOW_EXPORT ExpertModes expert_modes_from_params(const Params& p);

struct TabletopConfig {
  std::string name;
  std::vector<std::string> variants;
  int horizon = 300;
  double image_size = 84;
  PandaTool tool = PandaTool::kGripper;
  ExpertModes expert_modes = ExpertModes::kBoth;  // of make_expert()'s grasps
};

class EFFLOW_EXPORT TabletopTask : public Task {
 public:
  explicit TabletopTask(TabletopConfig config);
  ~TabletopTask() override;

  std::string name() const override { return config_.name; }
  std::vector<std::string> variants() const override { return config_.variants; }
  void reset(uint64_t seed, const std::string& variant, double scene_rotation_rad) override;
  void step(std::span<const double> action) override;
  int horizon() const override { return config_.horizon; }
  ExpertModes expert_modes() const { return config_.expert_modes; }
  int action_dim() const override { return 7; }
  double control_hz() const override { return 20.0; }
  ObservationDict observe(bool with_images) const override;
  std::map<std::string, ObservationSymmetry> observation_symmetry() const override;
  std::vector<std::string> cameras() const override;
  int image_size() const override { return static_cast<int>(config_.image_size); }
  std::vector<std::string> cameras_turning_with_scene() const override { return {"birdview"}; }
  Image render(const std::string& camera, int width, int height) const override;
  std::vector<double> get_state() const override;
  void set_state(std::span<const double> state) override;
  std::string env_kwargs_json() const override;

  // For experts, success tests and tests.
  const World& world() const { return *world_; }
  World& world() { return *world_; }
  int body(const std::string& name) const;  // index; InternalError when absent
  Eigen::Isometry3d body_pose(const std::string& name) const;
  Eigen::Isometry3d tcp_pose() const;
  double gripper_opening_m() const;  // mean finger opening
  // Both fingers touch the body.
  bool grasped(const std::string& name) const;
  bool touching(const std::string& a, const std::string& b) const;
  double scene_rotation_rad() const { return scene_rotation_rad_; }
  const std::string& variant() const { return variant_; }
  uint64_t seed() const { return seed_; }
  int steps_taken() const { return steps_; }
  const ControlReport& last_control() const { return last_control_; }
  // Rotation of the scene about the world z axis.
  Eigen::Isometry3d scene_frame() const;

  static Eigen::Isometry3d robot_base_pose();
  static constexpr double kTableHalfSize = 0.4;

 protected:
  // The task's bodies (the same list for every variant).
  virtual std::vector<BodySpec> bodies() const = 0;
  // Initial poses of bodies(), in the unrotated scene frame.
  virtual std::vector<Eigen::Isometry3d> sample_poses(Rng& rng,
                                                      const std::string& variant) const = 0;
  // Drawn-only extras in the unrotated scene frame (goal outlines).
  virtual std::vector<RenderShape> markers() const { return {}; }
  // Where the tool centre point starts, in the unrotated scene frame, given the bodies'
  // initial poses; none: the arm starts at its rest posture. The position turns with the
  // scene; the tool points down at the rest yaw, reached by IK from the rest posture.
  virtual std::optional<Eigen::Vector3d> initial_tool_position(
      Rng& rng, const std::string& variant, const std::vector<Eigen::Isometry3d>& poses) const {
    return std::nullopt;
  }

 private:
  void build_world();
  int state_size() const;

  TabletopConfig config_;
  std::vector<BodySpec> specs_;
  std::unique_ptr<World> world_;
  std::unique_ptr<ArmController> controller_;
  Rasterizer rasterizer_;
  std::string variant_;
  uint64_t seed_ = 0;
  double scene_rotation_rad_ = 0;
  int steps_ = 0;
  ControlReport last_control_;
  // The state given to set_state, returned by get_state until the next step: reading Bullet's
  // single-precision poses back would not give the same numbers, and replay starts from it.
  std::vector<double> state_as_set_;
};

// Helpers for building bodies.
EFFLOW_EXPORT BodyPart box_part(const Eigen::Vector3d& half_extents, const Eigen::Vector3f& color,
                                const Eigen::Isometry3d& local = Eigen::Isometry3d::Identity());
EFFLOW_EXPORT BodyPart
cylinder_part(double radius_m, double half_height_m, const Eigen::Vector3f& color,
              const Eigen::Isometry3d& local = Eigen::Isometry3d::Identity());
EFFLOW_EXPORT Eigen::Isometry3d planar_pose(double x, double y, double z, double yaw_rad);
EFFLOW_EXPORT double yaw_of(const Eigen::Isometry3d& pose);
// Uniform in [lo, hi).
inline double uniform(Rng& rng, double lo, double hi) { return lo + (hi - lo) * rng.uniform(); }

}  // namespace efflow::sim
