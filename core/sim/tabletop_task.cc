#include "efflow/sim/tabletop_task.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "efflow/base/error.h"
#include "efflow/sim/ik.h"
#include "efflow/sim/panda.h"
#include "efflow/sim/staged_expert.h"

namespace efflow::sim {

namespace {

constexpr int kRobotState = 2 + 2 * Panda::kStateDof;  // rotation, time, q, qd
constexpr int kBodyState = 13;                         // position, quaternion wxyz, v, w
const Eigen::Vector3f kTableColor(0.72f, 0.58f, 0.42f);

Eigen::Isometry3d rotation_about_z(double angle) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return t;
}

std::vector<float> quat_xyzw(const Eigen::Isometry3d& pose) {
  Eigen::Quaterniond q(pose.linear());
  q.normalize();
  // One sign convention (w >= 0) so observations are continuous for the same orientation.
  if (q.w() < 0) q.coeffs() *= -1;
  return {static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z()),
          static_cast<float>(q.w())};
}

ObservationArray floats(std::vector<float> values) {
  ObservationArray a;
  a.shape = {static_cast<int64_t>(values.size())};
  a.f32 = std::move(values);
  return a;
}

ObservationArray vec3(const Eigen::Vector3d& v) {
  return floats({static_cast<float>(v.x()), static_cast<float>(v.y()), static_cast<float>(v.z())});
}

ObservationArray image_array(const Image& image) {
  ObservationArray a;
  a.shape = {image.height, image.width, 3};
  a.u8 = image.rgb;
  return a;
}

}  // namespace

BodyPart box_part(const Eigen::Vector3d& half_extents, const Eigen::Vector3f& color,
                  const Eigen::Isometry3d& local) {
  BodyPart p;
  p.shape.kind = RenderShape::Kind::kBox;
  p.shape.half_extents = half_extents;
  p.shape.color = color;
  p.shape.local = local;
  return p;
}

BodyPart cylinder_part(double radius_m, double half_height_m, const Eigen::Vector3f& color,
                       const Eigen::Isometry3d& local) {
  BodyPart p;
  p.shape.kind = RenderShape::Kind::kCylinder;
  p.shape.radius_m = radius_m;
  p.shape.half_height_m = half_height_m;
  p.shape.color = color;
  p.shape.local = local;
  return p;
}

Eigen::Isometry3d planar_pose(double x, double y, double z, double yaw_rad) {
  Eigen::Isometry3d t = rotation_about_z(yaw_rad);
  t.translation() = Eigen::Vector3d(x, y, z);
  return t;
}

double yaw_of(const Eigen::Isometry3d& pose) {
  return std::atan2(pose.linear()(1, 0), pose.linear()(0, 0));
}

ParamSpec expert_modes_param_spec() {
  return {"expert_modes", ParamType::kString, std::string("both"),
          "grasps of the scripted expert (efflow collect): 'both' takes one of the two nearest "
          "grasp yaws at random (bimodal demonstrations), 'single' always the nearest, with the "
          "episode's other random choices unchanged",
          ParamDomain::one_of({"both", "single"})};
}

ExpertModes expert_modes_from_params(const Params& p) {
  // Checked against its choices before a task is built.
  return p.get_string("expert_modes") == "single" ? ExpertModes::kSingle : ExpertModes::kBoth;
}

TabletopTask::TabletopTask(TabletopConfig config) : config_(std::move(config)) {}
TabletopTask::~TabletopTask() = default;

Eigen::Isometry3d TabletopTask::robot_base_pose() {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = Eigen::Vector3d(-0.56, 0, 0);
  return t;
}

Eigen::Isometry3d TabletopTask::scene_frame() const {
  return rotation_about_z(scene_rotation_rad_);
}

int TabletopTask::state_size() const {
  return kRobotState + kBodyState * static_cast<int>(specs_.size());
}

void TabletopTask::build_world() {
  if (specs_.empty()) specs_ = bodies();
  controller_.reset();
  world_ = std::make_unique<World>();
  Eigen::Isometry3d table_pose = Eigen::Isometry3d::Identity();
  table_pose.translation() = Eigen::Vector3d(0, 0, -0.025);
  world_->add_body("table",
                   {box_part(Eigen::Vector3d(kTableHalfSize, kTableHalfSize, 0.025), kTableColor)},
                   0.0, table_pose, RenderLayer::kTable);
  world_->add_panda(robot_base_pose(), config_.tool);
  for (const BodySpec& spec : specs_)
    world_->add_body(spec.name, spec.parts, spec.mass_kg, Eigen::Isometry3d::Identity(), spec.layer,
                     spec.friction);
  const Eigen::Isometry3d frame = scene_frame();
  for (RenderShape marker : markers()) {
    marker.local = frame * marker.local;
    world_->add_marker(std::move(marker));
  }
  controller_ = std::make_unique<ArmController>(*world_);
}

void TabletopTask::reset(uint64_t seed, const std::string& variant, double scene_rotation_rad) {
  if (std::find(config_.variants.begin(), config_.variants.end(), variant) ==
      config_.variants.end()) {
    std::string known;
    for (const auto& v : config_.variants) known += (known.empty() ? "" : ", ") + v;
    throw UserError("task '" + config_.name + "' has no variant '" + variant +
                    "' (known: " + known + ")");
  }
  if (specs_.empty()) specs_ = bodies();
  variant_ = variant;
  seed_ = seed;
  Rng rng(seed);
  const std::vector<Eigen::Isometry3d> poses = sample_poses(rng, variant);
  EFFLOW_CHECK(poses.size() == specs_.size()) << config_.name << ": one pose per body";
  const Eigen::Isometry3d frame = rotation_about_z(scene_rotation_rad);
  std::vector<double> state(state_size(), 0.0);
  state[0] = scene_rotation_rad;
  const PandaModel& model = PandaModel::standard();
  Vector7d q = model.q_rest;
  if (const std::optional<Eigen::Vector3d> tool = initial_tool_position(rng, variant, poses)) {
    const Eigen::Isometry3d target = top_down_pose(frame * *tool, rest_tool_yaw());
    IkOptions options;
    options.max_iterations = 200;
    const IkResult ik =
        PandaIk(model, options).solve(robot_base_pose().inverse() * target, model.q_rest);
    EFFLOW_CHECK(ik.ok) << config_.name << ": no IK solution for the initial tool position "
                        << (frame * *tool).transpose() << " (error " << ik.position_error_m
                        << " m)";
    q = ik.q;
  }
  for (int i = 0; i < 7; ++i) state[2 + i] = q(i);
  // A pusher works with the fingers closed.
  state[2 + 7] = state[2 + 8] = config_.tool == PandaTool::kPusher ? 0.0 : model.finger_max_m;
  for (size_t b = 0; b < specs_.size(); ++b) {
    const Eigen::Isometry3d pose = frame * poses[b];
    double* s = &state[kRobotState + kBodyState * b];
    const Eigen::Quaterniond q(pose.linear());
    s[0] = pose.translation().x();
    s[1] = pose.translation().y();
    s[2] = pose.translation().z();
    s[3] = q.w();
    s[4] = q.x();
    s[5] = q.y();
    s[6] = q.z();
  }
  set_state(state);
}

void TabletopTask::step(std::span<const double> action) {
  if (action.size() != 7)
    throw UserError("task '" + config_.name + "': action has " + std::to_string(action.size()) +
                    " values, expected 7 (position, axis-angle, gripper)");
  EFFLOW_CHECK(world_) << "step before reset";
  state_as_set_.clear();
  last_control_ = controller_->apply(action_pose(action.data()), action[6]);
  ++steps_;
}

ObservationDict TabletopTask::observe(bool with_images) const {
  EFFLOW_CHECK(world_) << "observe before reset";
  ObservationDict obs;
  const Eigen::Isometry3d tcp = tcp_pose();
  obs["robot0_eef_pos"] = vec3(tcp.translation());
  obs["robot0_eef_quat"] = floats(quat_xyzw(tcp));
  const Eigen::Matrix<double, 9, 1> q = world_->panda().joint_positions();
  obs["robot0_gripper_qpos"] = floats({static_cast<float>(q(7)), static_cast<float>(-q(8))});
  std::vector<float> joints(7);
  for (int i = 0; i < 7; ++i) joints[i] = static_cast<float>(q(i));
  obs["robot0_joint_pos"] = floats(joints);
  for (const BodySpec& spec : specs_) {
    if (!spec.observed) continue;
    const Eigen::Isometry3d pose = body_pose(spec.name);
    obs[spec.name + "_pos"] = vec3(pose.translation());
    obs[spec.name + "_quat"] = floats(quat_xyzw(pose));
  }
  if (with_images) {
    const int n = image_size();
    for (const std::string& camera : cameras())
      obs[camera + "_image"] = image_array(render(camera, n, n));
  }
  return obs;
}

std::map<std::string, ObservationSymmetry> TabletopTask::observation_symmetry() const {
  std::map<std::string, ObservationSymmetry> out = {
      {"robot0_eef_pos", ObservationSymmetry::kPosition},
      {"robot0_eef_quat", ObservationSymmetry::kQuaternion},
      {"robot0_gripper_qpos", ObservationSymmetry::kInvariant},
      {"robot0_joint_pos", ObservationSymmetry::kNotEquivariant}};
  for (const BodySpec& spec : bodies()) {  // the same list for every variant, before any reset
    if (!spec.observed) continue;
    out[spec.name + "_pos"] = ObservationSymmetry::kPosition;
    out[spec.name + "_quat"] = ObservationSymmetry::kQuaternion;
  }
  return out;
}

std::vector<std::string> TabletopTask::cameras() const {
  return {"agentview", "robot0_eye_in_hand", "birdview"};
}

Image TabletopTask::render(const std::string& camera, int width, int height) const {
  EFFLOW_CHECK(world_) << "render before reset";
  Camera cam;
  if (camera == "agentview") {
    cam = look_at_camera(Eigen::Vector3d(0.55, 0.0, 0.45), Eigen::Vector3d(-0.1, 0.0, 0.05), 0.9);
  } else if (camera == "robot0_eye_in_hand") {
    Eigen::Isometry3d hand = world_->panda().link_pose(Panda::kHandLink);
    hand.translate(Eigen::Vector3d(0.06, 0.0, -0.02));
    cam.camera_to_world = hand;
    cam.fov_y_rad = 1.2;
  } else if (camera == "birdview") {
    // Orthographic, straight down, centred on the origin: rotating the scene about the
    // origin rotates this image about its centre. The table is the background (its square
    // edge would break that) and the robot is left out (it does not rotate with the scene;
    // its pose is in the low-dim observations, which rotate as vectors).
    cam.orthographic = true;
    cam.ortho_half_height_m = 0.3;
    cam.camera_to_world.linear().col(0) = Eigen::Vector3d(0, -1, 0);
    cam.camera_to_world.linear().col(1) = Eigen::Vector3d(-1, 0, 0);
    cam.camera_to_world.linear().col(2) = Eigen::Vector3d(0, 0, -1);
    cam.camera_to_world.translation() = Eigen::Vector3d(0, 0, 1.5);
    cam.background = kTableColor;
    cam.hidden_layers = {RenderLayer::kTable, RenderLayer::kArm, RenderLayer::kGripper};
  } else {
    throw UserError("task '" + config_.name + "' has no camera '" + camera +
                    "' (known: agentview, robot0_eye_in_hand, birdview)");
  }
  return rasterizer_.render(world_->render_items(), cam, width, height);
}

std::vector<double> TabletopTask::get_state() const {
  EFFLOW_CHECK(world_) << "get_state before reset";
  if (!state_as_set_.empty()) return state_as_set_;
  std::vector<double> state(state_size(), 0.0);
  state[0] = scene_rotation_rad_;
  state[1] = world_->time_s();
  const Eigen::Matrix<double, 9, 1> q = world_->panda().joint_positions();
  const Eigen::Matrix<double, 9, 1> qd = world_->panda().joint_velocities();
  for (int i = 0; i < 9; ++i) {
    state[2 + i] = q(i);
    state[2 + 9 + i] = qd(i);
  }
  for (size_t b = 0; b < specs_.size(); ++b) {
    const BodyState bs = world_->body_state(world_->find_body(specs_[b].name));
    double* s = &state[kRobotState + kBodyState * b];
    for (int i = 0; i < 3; ++i) {
      s[i] = bs.position(i);
      s[7 + i] = bs.linear_velocity(i);
      s[10 + i] = bs.angular_velocity(i);
    }
    s[3] = bs.orientation.w();
    s[4] = bs.orientation.x();
    s[5] = bs.orientation.y();
    s[6] = bs.orientation.z();
  }
  return state;
}

void TabletopTask::set_state(std::span<const double> state) {
  if (specs_.empty()) specs_ = bodies();
  if (static_cast<int>(state.size()) != state_size())
    throw UserError("task '" + config_.name + "': state has " + std::to_string(state.size()) +
                    " values, expected " + std::to_string(state_size()));
  scene_rotation_rad_ = state[0];
  state_as_set_.assign(state.begin(), state.end());
  // A fresh world: Bullet's contact caches and solver warm starts then match whatever
  // run started from this state, so the same actions give the same result.
  build_world();
  world_->set_time_s(state[1]);
  Eigen::Matrix<double, 9, 1> q, qd;
  for (int i = 0; i < 9; ++i) {
    q(i) = state[2 + i];
    qd(i) = state[2 + 9 + i];
  }
  world_->panda().set_joint_state(q, qd);
  for (size_t b = 0; b < specs_.size(); ++b) {
    const double* s = &state[kRobotState + kBodyState * b];
    BodyState bs;
    bs.position = Eigen::Vector3d(s[0], s[1], s[2]);
    bs.orientation = Eigen::Quaterniond(s[3], s[4], s[5], s[6]).normalized();
    bs.linear_velocity = Eigen::Vector3d(s[7], s[8], s[9]);
    bs.angular_velocity = Eigen::Vector3d(s[10], s[11], s[12]);
    world_->set_body_state(world_->find_body(specs_[b].name), bs);
  }
  steps_ = 0;
}

std::string TabletopTask::env_kwargs_json() const {
  const nlohmann::json kwargs = {
      {"variant", variant_},
      {"seed", seed_},
      {"scene_rotation_rad", scene_rotation_rad_},
      {"control_freq", 20},
      {"expert_modes", config_.expert_modes == ExpertModes::kSingle ? "single" : "both"},
      {"physics_dt_s", world_ ? world_->settings().dt_s : 1.0 / 240.0}};
  return kwargs.dump();
}

int TabletopTask::body(const std::string& name) const {
  const int id = world_->find_body(name);
  EFFLOW_CHECK(id >= 0) << "task " << config_.name << " has no body " << name;
  return id;
}

Eigen::Isometry3d TabletopTask::body_pose(const std::string& name) const {
  return world_->body_pose(body(name));
}

Eigen::Isometry3d TabletopTask::tcp_pose() const { return world_->panda().tcp_pose(); }

double TabletopTask::gripper_opening_m() const {
  const Eigen::Matrix<double, 9, 1> q = world_->panda().joint_positions();
  return 0.5 * (q(7) + q(8));
}

bool TabletopTask::grasped(const std::string& name) const {
  const btCollisionObject* object = world_->body_object(body(name));
  const Panda& panda = world_->panda();
  return world_->in_contact(panda.finger_object(Panda::kLeftFinger), object) &&
         world_->in_contact(panda.finger_object(Panda::kRightFinger), object);
}

bool TabletopTask::touching(const std::string& a, const std::string& b) const {
  return world_->in_contact(world_->body_object(body(a)), world_->body_object(body(b)), 0.003);
}

}  // namespace efflow::sim
