// The Bullet world of the manipulation tasks: a btMultiBodyDynamicsWorld with pybullet's
// contact settings (sim-notes.md), rigid bodies built from boxes and cylinders (alone or as
// compounds), and the render shapes that the rasteriser draws for every body and arm link.
//
// Depends on: Bullet (this header exposes Bullet types; plugins link Bullet through
// efflow_core), Eigen, efflow/base/error.h.
#pragma once

#include <Eigen/Geometry>
#include <memory>
#include <string>
#include <vector>

#include "efflow/sim/panda_model.h"
#include "efflow_export.h"

class btMultiBodyDynamicsWorld;
class btCollisionObject;
class btRigidBody;
class btCollisionShape;
class btDefaultCollisionConfiguration;
class btCollisionDispatcher;
class btBroadphaseInterface;
class btMultiBodyConstraintSolver;

namespace efflow::sim {

// One drawable primitive, in its owner's frame.
struct RenderShape {
  enum class Kind { kBox, kCylinder, kMesh };
  Kind kind = Kind::kBox;
  Eigen::Vector3d half_extents = Eigen::Vector3d::Zero();  // box
  double radius_m = 0, half_height_m = 0;                  // cylinder along local z
  std::vector<Eigen::Vector3f> mesh_vertices;              // mesh (triangles as index triples)
  std::vector<Eigen::Vector3i> mesh_triangles;
  Eigen::Isometry3d local = Eigen::Isometry3d::Identity();
  Eigen::Vector3f color{0.7f, 0.7f, 0.7f};
};

// A primitive of a body: geometry for both collision and drawing.
struct BodyPart {
  RenderShape shape;    // kBox or kCylinder
  bool collide = true;  // false: drawn only
};

// Which layer a drawn item belongs to, so cameras can leave some out (the bird's-eye view
// shows no arm links or hand, whose pose does not rotate with the scene; it does show a
// round tool such as the pusher, which looks the same at any yaw).
enum class RenderLayer { kTable, kFixture, kObject, kArm, kGripper, kTool, kMarker };

struct RenderItem {
  const RenderShape* shape;
  Eigen::Isometry3d world;  // owner pose * shape.local
  RenderLayer layer;
};

struct WorldSettings {
  double dt_s = 1.0 / 240.0;
  int solver_iterations = 50;
  double gravity = -9.81;
};

struct BodyState {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d linear_velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero();
};

class Panda;

class EFFLOW_EXPORT World {
 public:
  explicit World(WorldSettings settings = {});
  ~World();
  World(const World&) = delete;
  World& operator=(const World&) = delete;

  // Adds a body made of `parts` (mass 0: static). Returns its index. Friction: lateral.
  // A static body whose parts all have collide = false touches nothing (a goal region).
  int add_body(const std::string& name, std::vector<BodyPart> parts, double mass_kg,
               const Eigen::Isometry3d& pose, RenderLayer layer, double friction = 1.0);
  // Drawn-only geometry attached to the world (goal markers).
  void add_marker(RenderShape shape);
  Panda& add_panda(const Eigen::Isometry3d& base_pose, PandaTool tool = PandaTool::kGripper);

  int body_count() const { return static_cast<int>(bodies_.size()); }
  int find_body(const std::string& name) const;  // -1 when absent
  const std::string& body_name(int body) const;
  bool body_is_static(int body) const;
  Eigen::Isometry3d body_pose(int body) const;
  BodyState body_state(int body) const;
  void set_body_state(int body, const BodyState& state);

  Panda& panda();
  const Panda& panda() const;
  bool has_panda() const { return panda_ != nullptr; }

  void step();  // one fixed physics step of settings().dt_s
  double time_s() const { return time_s_; }
  void set_time_s(double t) { time_s_ = t; }
  const WorldSettings& settings() const { return settings_; }

  // True if the two collision objects have a contact closer than `max_distance_m`.
  bool in_contact(const btCollisionObject* a, const btCollisionObject* b,
                  double max_distance_m = 0.002) const;
  const btCollisionObject* body_object(int body) const;

  std::vector<RenderItem> render_items() const;
  btMultiBodyDynamicsWorld* bullet() { return world_.get(); }

  // Collision groups: arm links touch nothing (drawn only), the gripper touches objects and
  // fixtures.
  static constexpr int kGroupStatic = 1, kGroupObject = 2, kGroupGripper = 4, kGroupArm = 8;

 private:
  struct Body;
  WorldSettings settings_;
  std::unique_ptr<btDefaultCollisionConfiguration> configuration_;
  std::unique_ptr<btCollisionDispatcher> dispatcher_;
  std::unique_ptr<btBroadphaseInterface> broadphase_;
  std::unique_ptr<btMultiBodyConstraintSolver> solver_;
  std::unique_ptr<btMultiBodyDynamicsWorld> world_;
  std::vector<std::unique_ptr<Body>> bodies_;
  std::vector<RenderShape> markers_;
  std::unique_ptr<Panda> panda_;
  double time_s_ = 0;
};

}  // namespace efflow::sim
