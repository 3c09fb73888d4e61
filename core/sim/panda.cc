#include "efflow/sim/panda.h"

#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyGearConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointLimitConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointMotor.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>
#include <btBulletDynamicsCommon.h>

#include "efflow/base/error.h"

namespace efflow::sim {

namespace {

btVector3 to_bt(const Eigen::Vector3d& v) { return btVector3(v.x(), v.y(), v.z()); }
btQuaternion to_bt(const Eigen::Quaterniond& q) { return btQuaternion(q.x(), q.y(), q.z(), q.w()); }

Eigen::Isometry3d from_bt(const btTransform& t) {
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  const btQuaternion q = t.getRotation();
  out.linear() = Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z()).normalized().toRotationMatrix();
  out.translation() = Eigen::Vector3d(t.getOrigin().x(), t.getOrigin().y(), t.getOrigin().z());
  return out;
}

// Approximate link masses (kg) from Franka's published inertial parameters.
constexpr std::array<double, 7> kLinkMass{4.97, 0.65, 3.23, 3.59, 1.23, 1.67, 0.74};
constexpr double kHandMass = 0.73, kFingerMass = 0.05;
// Hand collision box (the part between the flange and the fingers) and finger boxes.
const Eigen::Vector3d kHandHalf(0.025, 0.1, 0.029);
const Eigen::Vector3d kFingerHalf(0.01, 0.006, 0.027);

btVector3 box_inertia(double mass, const Eigen::Vector3d& half) {
  const Eigen::Vector3d e = 2 * half;
  return btVector3(mass / 12 * (e.y() * e.y() + e.z() * e.z()),
                   mass / 12 * (e.x() * e.x() + e.z() * e.z()),
                   mass / 12 * (e.x() * e.x() + e.y() * e.y()));
}

RenderShape cylinder_between(const Eigen::Vector3d& from, const Eigen::Vector3d& to, double radius,
                             const Eigen::Vector3f& color) {
  RenderShape s;
  s.kind = RenderShape::Kind::kCylinder;
  s.radius_m = radius;
  const Eigen::Vector3d d = to - from;
  s.half_height_m = 0.5 * d.norm();
  s.local = Eigen::Isometry3d::Identity();
  s.local.translation() = 0.5 * (from + to);
  s.local.linear() = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), d.normalized())
                         .toRotationMatrix();
  s.color = color;
  return s;
}

RenderShape box_shape(const Eigen::Vector3d& half, const Eigen::Vector3f& color) {
  RenderShape s;
  s.kind = RenderShape::Kind::kBox;
  s.half_extents = half;
  s.color = color;
  return s;
}

}  // namespace

Panda::Panda(World& world, const Eigen::Isometry3d& base_pose, const PandaModel& model,
             PandaTool tool)
    : world_(world), model_(model), tool_(tool), base_pose_(base_pose) {
  const double dt = world.settings().dt_s;
  body_owner_ = std::make_unique<btMultiBody>(kLinkCount, 0.0, btVector3(0, 0, 0),
                                              /*fixedBase=*/true, /*canSleep=*/false);
  body_ = body_owner_.get();
  const Eigen::Quaterniond base_q(base_pose.linear());
  body_->setBaseWorldTransform(btTransform(to_bt(base_q), to_bt(base_pose.translation())));
  const Eigen::Vector3f white(0.92f, 0.92f, 0.92f), dark(0.25f, 0.25f, 0.28f);

  // Arm links: each link frame is its joint's DH frame (centre of mass placed there; the
  // position motors dominate the dynamics, so the exact mass distribution does not matter).
  for (int i = 0; i < 7; ++i) {
    const Eigen::Isometry3d joint =
        dh_transform<double>(model.a_m[i], model.d_m[i], model.alpha_rad[i], 0.0);
    const Eigen::Quaterniond rot(joint.linear());
    const double m = kLinkMass[i];
    body_->setupRevolute(i, m, btVector3(0.02 * m, 0.02 * m, 0.02 * m), i - 1, to_bt(rot.inverse()),
                         btVector3(0, 0, 1), to_bt(joint.translation()), btVector3(0, 0, 0),
                         /*disableParentCollision=*/true);
    // Drawn: a joint housing and a limb towards the next joint (or the flange).
    Eigen::Vector3d next(0, 0, model.flange_d_m);
    if (i < 6)
      next = dh_transform<double>(model.a_m[i + 1], model.d_m[i + 1], model.alpha_rad[i + 1], 0.0)
                 .translation();
    link_shapes_[i].push_back(
        cylinder_between(Eigen::Vector3d(0, 0, -0.06), Eigen::Vector3d(0, 0, 0.06), 0.06, dark));
    if (next.norm() > 1e-6)
      link_shapes_[i].push_back(cylinder_between(Eigen::Vector3d::Zero(), next, 0.05, white));
  }
  // Hand: fixed on the flange, rotated about z; its centre of mass sits in the middle of
  // the hand box, so the finger pivots are given relative to it.
  const Eigen::Isometry3d hand = panda_hand_in_joint7(model);
  hand_com_in_hand_ = Eigen::Isometry3d::Identity();
  hand_com_in_hand_.translation() = Eigen::Vector3d(0, 0, kHandHalf.z());
  body_->setupFixed(kHandLink, kHandMass, box_inertia(kHandMass, kHandHalf), 6,
                    to_bt(Eigen::Quaterniond(hand.linear()).inverse()), to_bt(hand.translation()),
                    to_bt(hand_com_in_hand_.translation()), true);
  link_shapes_[kHandLink].push_back(box_shape(kHandHalf, Eigen::Vector3f(0.85f, 0.85f, 0.88f)));
  // The pusher, in the hand link's frame (whose origin is the hand box centre): from inside
  // the hand box down to kPusherTipBelowTcpM below the tool centre point.
  const double pusher_top = 2 * kHandHalf.z() - 0.01;
  const double pusher_tip = model.tcp_offset_m + kPusherTipBelowTcpM;
  const Eigen::Vector3d pusher_from(0, 0, pusher_top - kHandHalf.z());
  const Eigen::Vector3d pusher_to(0, 0, pusher_tip - kHandHalf.z());
  if (tool == PandaTool::kPusher)
    tool_shapes_.push_back(cylinder_between(pusher_from, pusher_to, kPusherRadiusM,
                                            Eigen::Vector3f(0.2f, 0.35f, 0.75f)));
  // Fingers: pivot at finger_z in the hand frame, sliding outwards; the right finger's frame
  // is the left's turned by pi about z, so both open along their own +y.
  const Eigen::Vector3d finger_pivot(0, 0, model.finger_z_m - kHandHalf.z());
  const Eigen::Vector3d finger_com(0, kFingerHalf.y(), kFingerHalf.z());
  for (int f = 0; f < 2; ++f) {
    const int link = f == 0 ? kLeftFinger : kRightFinger;
    const Eigen::Quaterniond rot(Eigen::AngleAxisd(f == 0 ? 0.0 : M_PI, Eigen::Vector3d::UnitZ()));
    body_->setupPrismatic(link, kFingerMass, box_inertia(kFingerMass, kFingerHalf), kHandLink,
                          to_bt(rot.inverse()), btVector3(0, 1, 0), to_bt(finger_pivot),
                          to_bt(finger_com), true);
    link_shapes_[link].push_back(box_shape(kFingerHalf, dark));
  }
  body_->finalizeMultiDof();
  body_->setHasSelfCollision(false);
  body_->setLinearDamping(0.0);
  body_->setAngularDamping(0.0);

  btMultiBodyDynamicsWorld* bw = world.bullet();
  bw->addMultiBody(body_, World::kGroupArm, 0);

  // Colliders. Arm links get a small sphere that touches nothing (their poses are read from
  // it); hand and fingers collide with objects and fixtures.
  for (int i = 0; i < kLinkCount; ++i) {
    std::unique_ptr<btCollisionShape> shape;
    int group = World::kGroupArm, mask = 0;
    if (i < 7) {
      shape = std::make_unique<btSphereShape>(0.01);
    } else if (i == kHandLink && tool == PandaTool::kPusher) {
      // No child AABB tree: see World::add_body.
      auto compound = std::make_unique<btCompoundShape>(/*enableDynamicAabbTree=*/false);
      auto hand_box = std::make_unique<btBoxShape>(to_bt(kHandHalf));
      // The pusher collides as a sphere at its tip: Bullet's sphere-box test is exact, while
      // its cylinder-box and hull-box contacts (GJK) were measured 1-3 mm off at this size.
      // Against the side of a block up to 2 r high whose top is above the sphere's centre,
      // a sphere touches exactly where the drawn cylinder would.
      auto pusher = std::make_unique<btSphereShape>(kPusherRadiusM);
      hand_box->setMargin(0.001);
      compound->addChildShape(btTransform::getIdentity(), hand_box.get());
      compound->addChildShape(btTransform(btQuaternion::getIdentity(),
                                          to_bt(pusher_to - Eigen::Vector3d(0, 0, kPusherRadiusM))),
                              pusher.get());
      shapes_.push_back(std::move(hand_box));
      shapes_.push_back(std::move(pusher));
      shape = std::move(compound);
      group = World::kGroupGripper;
      mask = World::kGroupStatic | World::kGroupObject;
    } else {
      shape = std::make_unique<btBoxShape>(to_bt(i == kHandLink ? kHandHalf : kFingerHalf));
      group = World::kGroupGripper;
      mask = World::kGroupStatic | World::kGroupObject;
    }
    shape->setMargin(0.001);
    auto collider = std::make_unique<btMultiBodyLinkCollider>(body_, i);
    collider->setCollisionShape(shape.get());
    collider->setFriction(1.0);
    if (i >= kLeftFinger) {
      collider->setSpinningFriction(0.1);
      collider->setContactStiffnessAndDamping(30000, 1000);
      collider->setCollisionFlags(collider->getCollisionFlags() |
                                  btCollisionObject::CF_HAS_FRICTION_ANCHOR);
    }
    bw->addCollisionObject(collider.get(), group, mask);
    body_->getLink(i).m_collider = collider.get();
    shapes_.push_back(std::move(shape));
    colliders_.push_back(std::move(collider));
  }

  // Joint limits and position motors.
  for (int i = 0; i < 9; ++i) {
    const int link = i < 7 ? i : i + 1;
    const double lo = i < 7 ? model.q_min[i] : 0.0;
    const double hi = i < 7 ? model.q_max[i] : model.finger_max_m;
    auto* limit = new btMultiBodyJointLimitConstraint(body_, link, lo, hi);
    bw->addMultiBodyConstraint(limit);
    const double force = i < 7 ? model.torque_limit[i] : kFingerForceN;
    auto motor = std::make_unique<btMultiBodyJointMotor>(body_, link, 0.0, force * dt);
    bw->addMultiBodyConstraint(motor.get());
    motors_.push_back(std::move(motor));
  }
  // Couple the fingers so they close symmetrically and hold firmly (sim-notes.md).
  gear_ = std::make_unique<btMultiBodyGearConstraint>(
      body_, kLeftFinger, body_, kRightFinger, btVector3(0, 0, 0), btVector3(0, 0, 0),
      btMatrix3x3::getIdentity(), btMatrix3x3::getIdentity());
  gear_->setGearRatio(-1);
  gear_->setErp(0.1);
  gear_->setMaxAppliedImpulse(50 * dt);
  bw->addMultiBodyConstraint(gear_.get());

  Eigen::Matrix<double, 9, 1> q0, zero = Eigen::Matrix<double, 9, 1>::Zero();
  q0.head<7>() = model.q_rest;
  q0(7) = q0(8) = model.finger_max_m;
  set_joint_state(q0, zero);
}

Panda::~Panda() {
  btMultiBodyDynamicsWorld* bw = world_.bullet();
  // Limits were allocated without an owner here; find them through the world.
  for (int i = bw->getNumMultiBodyConstraints() - 1; i >= 0; --i) {
    btMultiBodyConstraint* c = bw->getMultiBodyConstraint(i);
    if (c->getMultiBodyA() != body_) continue;
    bw->removeMultiBodyConstraint(c);
    bool owned = c == gear_.get();
    for (auto& m : motors_) owned = owned || c == m.get();
    if (!owned) delete c;
  }
  for (auto& c : colliders_) bw->removeCollisionObject(c.get());
  bw->removeMultiBody(body_);
}

Eigen::Matrix<double, 9, 1> Panda::joint_positions() const {
  Eigen::Matrix<double, 9, 1> q;
  for (int i = 0; i < 7; ++i) q(i) = body_->getJointPos(i);
  q(7) = body_->getJointPos(kLeftFinger);
  q(8) = body_->getJointPos(kRightFinger);
  return q;
}

Eigen::Matrix<double, 9, 1> Panda::joint_velocities() const {
  Eigen::Matrix<double, 9, 1> qd;
  for (int i = 0; i < 7; ++i) qd(i) = body_->getJointVel(i);
  qd(7) = body_->getJointVel(kLeftFinger);
  qd(8) = body_->getJointVel(kRightFinger);
  return qd;
}

void Panda::set_joint_state(const Eigen::Matrix<double, 9, 1>& q,
                            const Eigen::Matrix<double, 9, 1>& qd) {
  for (int i = 0; i < 9; ++i) {
    const int link = i < 7 ? i : i + 1;
    body_->setJointPos(link, q(i));
    body_->setJointVel(link, qd(i));
  }
  btAlignedObjectArray<btQuaternion> scratch_q;
  btAlignedObjectArray<btVector3> scratch_m;
  body_->forwardKinematics(scratch_q, scratch_m);
  body_->updateCollisionObjectWorldTransforms(scratch_q, scratch_m);
  set_arm_target(q.head<7>());
  set_finger_target(0.5 * (q(7) + q(8)));
}

void Panda::set_arm_target(const Vector7d& q) {
  for (int i = 0; i < 7; ++i) {
    motors_[i]->setPositionTarget(q(i), /*kp=*/0.5);
    motors_[i]->setVelocityTarget(0.0, /*kd=*/1.0);
  }
}

void Panda::set_finger_target(double opening_m) {
  for (int i = 7; i < 9; ++i) {
    motors_[i]->setPositionTarget(opening_m, /*kp=*/0.2);
    motors_[i]->setVelocityTarget(0.0, /*kd=*/1.0);
  }
}

Eigen::Isometry3d Panda::link_pose(int link) const {
  return from_bt(colliders_.at(link)->getWorldTransform());
}

Eigen::Isometry3d Panda::tcp_pose() const {
  Eigen::Isometry3d tcp = link_pose(kHandLink);
  tcp.translate(Eigen::Vector3d(0, 0, model_.tcp_offset_m - hand_com_in_hand_.translation().z()));
  return tcp;
}

const btCollisionObject* Panda::finger_object(int finger_link) const {
  return colliders_.at(finger_link).get();
}
const btCollisionObject* Panda::hand_object() const { return colliders_.at(kHandLink).get(); }

std::vector<RenderItem> Panda::render_items() const {
  std::vector<RenderItem> items;
  for (int i = 0; i < kLinkCount; ++i) {
    const Eigen::Isometry3d pose = link_pose(i);
    const RenderLayer layer = i < 7 ? RenderLayer::kArm : RenderLayer::kGripper;
    for (const RenderShape& s : link_shapes_[i]) items.push_back({&s, pose * s.local, layer});
  }
  const Eigen::Isometry3d hand = link_pose(kHandLink);
  for (const RenderShape& s : tool_shapes_)
    items.push_back({&s, hand * s.local, RenderLayer::kTool});
  return items;
}

}  // namespace efflow::sim
