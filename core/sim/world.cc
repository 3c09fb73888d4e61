#include "efflow/sim/world.h"

#include <BulletCollision/CollisionDispatch/btCollisionObject.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <btBulletDynamicsCommon.h>

#include "efflow/base/error.h"
#include "efflow/sim/panda.h"

extern btScalar gContactBreakingThreshold;

namespace efflow::sim {

namespace {

btVector3 to_bt(const Eigen::Vector3d& v) { return btVector3(v.x(), v.y(), v.z()); }

btTransform to_bt(const Eigen::Isometry3d& t) {
  const Eigen::Quaterniond q(t.linear());
  return btTransform(btQuaternion(q.x(), q.y(), q.z(), q.w()), to_bt(t.translation()));
}

Eigen::Isometry3d from_bt(const btTransform& t) {
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  const btQuaternion q = t.getRotation();
  out.linear() = Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z()).normalized().toRotationMatrix();
  out.translation() = Eigen::Vector3d(t.getOrigin().x(), t.getOrigin().y(), t.getOrigin().z());
  return out;
}

std::unique_ptr<btCollisionShape> make_primitive(const RenderShape& shape) {
  std::unique_ptr<btCollisionShape> out;
  if (shape.kind == RenderShape::Kind::kBox) {
    out = std::make_unique<btBoxShape>(to_bt(shape.half_extents));
  } else if (shape.kind == RenderShape::Kind::kCylinder) {
    out = std::make_unique<btCylinderShapeZ>(
        btVector3(shape.radius_m, shape.radius_m, shape.half_height_m));
  } else {
    EFFLOW_CHECK(false) << "meshes are drawn only";
  }
  // Bullet's default convex margin (0.04 m) is as large as a cube (sim-notes.md).
  out->setMargin(0.001);
  return out;
}

}  // namespace

struct World::Body {
  std::string name;
  std::vector<BodyPart> parts;
  std::vector<std::unique_ptr<btCollisionShape>> shapes;  // children first, compound last
  std::unique_ptr<btDefaultMotionState> motion;
  std::unique_ptr<btRigidBody> rigid;
  RenderLayer layer;
  double mass_kg;
};

World::World(WorldSettings settings) : settings_(settings) {
  configuration_ = std::make_unique<btDefaultCollisionConfiguration>();
  dispatcher_ = std::make_unique<btCollisionDispatcher>(configuration_.get());
  broadphase_ = std::make_unique<btDbvtBroadphase>();
  solver_ = std::make_unique<btMultiBodyConstraintSolver>();
  world_ = std::make_unique<btMultiBodyDynamicsWorld>(dispatcher_.get(), broadphase_.get(),
                                                      solver_.get(), configuration_.get());
  world_->setGravity(btVector3(0, 0, settings_.gravity));
  btContactSolverInfo& info = world_->getSolverInfo();
  // pybullet's settings, which make grasps hold (sim-notes.md).
  info.m_erp2 = 0.08;
  info.m_frictionERP = 0.2;
  info.m_linearSlop = 1e-5;
  info.m_numIterations = settings_.solver_iterations;
  info.m_minimumSolverBatchSize = 0;
  info.m_warmstartingFactor = 0.1;
  info.m_leastSquaresResidualThreshold = 1e-7;
  info.m_timeStep = settings_.dt_s;
  gContactBreakingThreshold = 0.02;
}

World::~World() {
  // Bullet objects reference each other; remove in reverse order of creation.
  panda_.reset();
  for (auto& body : bodies_)
    if (body->rigid) world_->removeRigidBody(body->rigid.get());
  bodies_.clear();
}

int World::add_body(const std::string& name, std::vector<BodyPart> parts, double mass_kg,
                    const Eigen::Isometry3d& pose, RenderLayer layer, double friction) {
  auto body = std::make_unique<Body>();
  body->name = name;
  body->layer = layer;
  body->mass_kg = mass_kg;
  body->parts = std::move(parts);
  std::vector<const BodyPart*> colliding;
  for (const BodyPart& part : body->parts)
    if (part.collide) colliding.push_back(&part);
  // A static body may be drawn-only (a goal region): it keeps a pose in the state and the
  // observations but collides with nothing.
  const bool ghost = colliding.empty();
  EFFLOW_CHECK(!ghost || mass_kg == 0) << "body " << name << " has mass but no collision geometry";
  btCollisionShape* shape = nullptr;
  if (ghost) {
    body->shapes.push_back(std::make_unique<btSphereShape>(0.001));
    shape = body->shapes.back().get();
  } else if (colliding.size() == 1 &&
             colliding[0]->shape.local.isApprox(Eigen::Isometry3d::Identity())) {
    body->shapes.push_back(make_primitive(colliding[0]->shape));
    shape = body->shapes.back().get();
  } else {
    // Without the child AABB tree: when both shapes of a pair have one, Bullet's
    // compound-compound algorithm misses contacts until they are millimetres deep (measured:
    // a pusher went 4 mm into a T block before any contact point appeared). Our compounds
    // have a handful of children, so testing them all costs nothing.
    auto compound = std::make_unique<btCompoundShape>(/*enableDynamicAabbTree=*/false);
    for (const BodyPart* part : colliding) {
      body->shapes.push_back(make_primitive(part->shape));
      compound->addChildShape(to_bt(part->shape.local), body->shapes.back().get());
    }
    compound->setMargin(0.001);
    body->shapes.push_back(std::move(compound));
    shape = body->shapes.back().get();
  }
  btVector3 inertia(0, 0, 0);
  if (mass_kg > 0) shape->calculateLocalInertia(mass_kg, inertia);
  body->motion = std::make_unique<btDefaultMotionState>(to_bt(pose));
  btRigidBody::btRigidBodyConstructionInfo info(mass_kg, body->motion.get(), shape, inertia);
  info.m_friction = friction;
  body->rigid = std::make_unique<btRigidBody>(info);
  body->rigid->setSpinningFriction(0.001);
  body->rigid->setRollingFriction(0.0);
  body->rigid->setCollisionFlags(body->rigid->getCollisionFlags() |
                                 btCollisionObject::CF_HAS_FRICTION_ANCHOR);
  body->rigid->setActivationState(DISABLE_DEACTIVATION);
  const int group = mass_kg > 0 ? kGroupObject : kGroupStatic;
  const int mask =
      mass_kg > 0 ? (kGroupStatic | kGroupObject | kGroupGripper) : (kGroupObject | kGroupGripper);
  world_->addRigidBody(body->rigid.get(), ghost ? 0 : group, ghost ? 0 : mask);
  bodies_.push_back(std::move(body));
  return static_cast<int>(bodies_.size()) - 1;
}

void World::add_marker(RenderShape shape) { markers_.push_back(std::move(shape)); }

Panda& World::add_panda(const Eigen::Isometry3d& base_pose, PandaTool tool) {
  EFFLOW_CHECK(!panda_) << "one Panda per world";
  panda_ = std::make_unique<Panda>(*this, base_pose, PandaModel::standard(), tool);
  return *panda_;
}

int World::find_body(const std::string& name) const {
  for (size_t i = 0; i < bodies_.size(); ++i)
    if (bodies_[i]->name == name) return static_cast<int>(i);
  return -1;
}

const std::string& World::body_name(int body) const { return bodies_.at(body)->name; }
bool World::body_is_static(int body) const { return bodies_.at(body)->mass_kg <= 0; }

Eigen::Isometry3d World::body_pose(int body) const {
  return from_bt(bodies_.at(body)->rigid->getWorldTransform());
}

BodyState World::body_state(int body) const {
  const btRigidBody& rigid = *bodies_.at(body)->rigid;
  BodyState s;
  const btTransform& t = rigid.getWorldTransform();
  s.position = Eigen::Vector3d(t.getOrigin().x(), t.getOrigin().y(), t.getOrigin().z());
  const btQuaternion q = t.getRotation();
  s.orientation = Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z());
  const btVector3& v = rigid.getLinearVelocity();
  const btVector3& w = rigid.getAngularVelocity();
  s.linear_velocity = Eigen::Vector3d(v.x(), v.y(), v.z());
  s.angular_velocity = Eigen::Vector3d(w.x(), w.y(), w.z());
  return s;
}

void World::set_body_state(int body, const BodyState& s) {
  btRigidBody& rigid = *bodies_.at(body)->rigid;
  const Eigen::Quaterniond& q = s.orientation;
  const btTransform t(btQuaternion(q.x(), q.y(), q.z(), q.w()), to_bt(s.position));
  rigid.setWorldTransform(t);
  rigid.setInterpolationWorldTransform(t);
  rigid.getMotionState()->setWorldTransform(t);
  if (!body_is_static(body)) {
    rigid.setLinearVelocity(to_bt(s.linear_velocity));
    rigid.setAngularVelocity(to_bt(s.angular_velocity));
    rigid.setInterpolationLinearVelocity(to_bt(s.linear_velocity));
    rigid.setInterpolationAngularVelocity(to_bt(s.angular_velocity));
  }
  world_->updateSingleAabb(&rigid);
}

Panda& World::panda() {
  EFFLOW_CHECK(panda_) << "world has no Panda";
  return *panda_;
}
const Panda& World::panda() const {
  EFFLOW_CHECK(panda_) << "world has no Panda";
  return *panda_;
}

void World::step() {
  // Exactly one fixed step per call (maxSubSteps = 0 uses the given step as is).
  world_->stepSimulation(settings_.dt_s, 0, settings_.dt_s);
  time_s_ += settings_.dt_s;
}

bool World::in_contact(const btCollisionObject* a, const btCollisionObject* b,
                       double max_distance_m) const {
  const int n = dispatcher_->getNumManifolds();
  for (int i = 0; i < n; ++i) {
    const btPersistentManifold* m = dispatcher_->getManifoldByIndexInternal(i);
    const bool match =
        (m->getBody0() == a && m->getBody1() == b) || (m->getBody0() == b && m->getBody1() == a);
    if (!match) continue;
    for (int c = 0; c < m->getNumContacts(); ++c)
      if (m->getContactPoint(c).getDistance() <= max_distance_m) return true;
  }
  return false;
}

const btCollisionObject* World::body_object(int body) const {
  return bodies_.at(body)->rigid.get();
}

std::vector<RenderItem> World::render_items() const {
  std::vector<RenderItem> items;
  for (const auto& body : bodies_) {
    const Eigen::Isometry3d pose = from_bt(body->rigid->getWorldTransform());
    for (const BodyPart& part : body->parts)
      items.push_back({&part.shape, pose * part.shape.local, body->layer});
  }
  for (const RenderShape& marker : markers_)
    items.push_back({&marker, marker.local, RenderLayer::kMarker});
  if (panda_) {
    std::vector<RenderItem> arm = panda_->render_items();
    items.insert(items.end(), arm.begin(), arm.end());
  }
  return items;
}

}  // namespace efflow::sim
