// The Task interface: a simulated (or toy) environment that a policy is evaluated in and that
// scripted experts collect demonstrations from. Tasks are plugins (kind "task"); the shared
// machinery of the Bullet tasks (world, Panda, IK, controller, renderer) lives beside this file.
//
// Depends on: efflow/base/error.h and the observation types of policy/observation.h.
// Observations are plain float/uint8 arrays so that sim code needs no tensors; the policy side
// converts them.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "efflow/base/error.h"
#include "efflow/policy/observation.h"
#include "efflow_export.h"

namespace efflow {

// An RGB image, row-major, 3 bytes per pixel.
struct Image {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgb;
};

class Task;

// A scripted demonstrator. It keeps its own phase between calls and draws its random choices
// (grasp, approach, timing) from the seed it was made with.
class EFFLOW_EXPORT Expert {
 public:
  virtual ~Expert() = default;
  // The next action (same layout as Task::step) for the task's current state.
  virtual std::vector<double> act(const Task& task) = 0;
};

class EFFLOW_EXPORT Task {
 public:
  static constexpr const char* kKind = "task";
  virtual ~Task() = default;

  virtual std::string name() const = 0;
  virtual std::vector<std::string> variants() const = 0;  // e.g. {"D0", "D1"}

  // Starts an episode. The whole scene (objects, goals, not the robot) is rotated about the
  // vertical axis through the world origin by `scene_rotation_rad`. UserError on an unknown
  // variant.
  virtual void reset(uint64_t seed, const std::string& variant,
                     double scene_rotation_rad = 0.0) = 0;
  // Applies one control step. Bullet tasks: action = [x, y, z, axis-angle (3), gripper] with
  // the absolute tool pose in the world frame and gripper -1 open .. +1 closed.
  virtual void step(std::span<const double> action) = 0;
  virtual bool success() const = 0;
  virtual double reward() const { return success() ? 1.0 : 0.0; }
  // How far the scene is from the task's goal, by named measure with its unit in the name
  // (push_t: "position_mm", "heading_deg"). Evaluations record them per episode at its end and
  // where its reward was best, so that a failed episode says how it failed. Empty: none.
  virtual std::vector<std::pair<std::string, double>> goal_errors() const { return {}; }
  virtual int horizon() const = 0;  // maximum control steps per episode
  virtual int action_dim() const = 0;
  virtual double control_hz() const = 0;

  // Low-dim observations (robomimic names); images too when `with_images`.
  virtual ObservationDict observe(bool with_images) const = 0;
  // The symmetry of each low-dim observation key observe() returns.
  virtual std::map<std::string, ObservationSymmetry> observation_symmetry() const { return {}; }
  virtual std::vector<std::string> cameras() const { return {}; }
  // The cameras whose image turns exactly with the scene when it turns about the vertical axis
  // through the world origin (an orthographic view from above, centred there): the views an
  // equivariant image encoder is exact on. A perspective side view (MimicGen's agent view) or
  // the eye-in-hand view does not turn so.
  virtual std::vector<std::string> cameras_turning_with_scene() const { return {}; }
  // The side in pixels of the square image observe(true) gives for each camera (0: no
  // cameras, or not declared): a policy trained on other images cannot be evaluated here.
  virtual int image_size() const { return 0; }
  // Draws the current scene from a camera in cameras(); UserError for an unknown camera.
  virtual Image render(const std::string& camera, int width, int height) const {
    throw UserError("task '" + name() + "' has no camera '" + camera + "'");
  }

  // Full simulator state (robomimic "states"); set_state(get_state()) restores it so that the
  // same actions give the same result.
  virtual std::vector<double> get_state() const = 0;
  virtual void set_state(std::span<const double> state) = 0;

  // The environment description stored in a dataset's env_args (JSON object text).
  virtual std::string env_kwargs_json() const { return "{}"; }

  // Scripted expert; UserError when the task has none.
  virtual std::unique_ptr<Expert> make_expert(uint64_t seed) const {
    throw UserError("task '" + name() + "' has no scripted expert");
  }
};

}  // namespace efflow
