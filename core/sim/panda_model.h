// The Franka Panda's kinematic model (modified DH, Craig convention) and its forward
// kinematics, templated so that Ceres can differentiate it (AutoDiff) for the IK.
//
// Following Pinocchio's Model/Data split, PandaModel is constant data shared by everything
// that needs the arm's geometry: the Bullet multibody (panda.cc), the IK (ik.cc) and tests.
// Depends on: Eigen only.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <cmath>

#include "efflow_export.h"

namespace efflow::sim {

using Vector7d = Eigen::Matrix<double, 7, 1>;

// What the hand carries. kPusher adds a round pusher (a cylinder along the hand's z, fixed
// to the hand and reaching below the fingertips) for planar pushing with the fingers closed.
enum class PandaTool { kGripper, kPusher };

struct EFFLOW_EXPORT PandaModel {
  static constexpr int kArmDof = 7;
  // Modified DH parameters of joint i (a(i-1), d(i), alpha(i-1)), from the Franka docs.
  std::array<double, 7> a_m{0, 0, 0, 0.0825, -0.0825, 0, 0.088};
  std::array<double, 7> d_m{0.333, 0, 0.316, 0, 0.384, 0, 0};
  std::array<double, 7> alpha_rad{0, -M_PI / 2, M_PI / 2, M_PI / 2, -M_PI / 2, M_PI / 2, M_PI / 2};
  std::array<double, 7> q_min{-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973};
  std::array<double, 7> q_max{2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973};
  std::array<double, 7> velocity_limit{2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61};
  std::array<double, 7> torque_limit{87, 87, 87, 87, 12, 12, 12};
  double flange_d_m = 0.107;        // joint 7 frame to flange along z
  double hand_yaw_rad = -M_PI / 4;  // hand mounted on the flange rotated about z
  double tcp_offset_m = 0.1034;     // tool centre point along the hand's z
  double finger_z_m = 0.0584;       // finger joint origins in the hand frame
  double finger_max_m = 0.04;       // each finger's travel (0.08 m fully open)
  // A comfortable pose with the tool pointing down above the table; the IK pulls towards it.
  Vector7d q_rest = (Vector7d() << 0.0, -0.3, 0.0, -2.2, 0.0, 1.9, M_PI / 4).finished();

  static const PandaModel& standard();
};

// Joint-frame transform of modified DH: RotX(alpha) * TransX(a) * RotZ(theta) * TransZ(d).
template <class T>
Eigen::Transform<T, 3, Eigen::Isometry> dh_transform(double a, double d, double alpha, T theta) {
  using std::cos;
  using std::sin;
  const T ct = cos(theta), st = sin(theta);
  const double ca = std::cos(alpha), sa = std::sin(alpha);
  Eigen::Transform<T, 3, Eigen::Isometry> t = Eigen::Transform<T, 3, Eigen::Isometry>::Identity();
  t.matrix()(0, 0) = ct;
  t.matrix()(0, 1) = -st;
  t.matrix()(0, 2) = T(0);
  t.matrix()(0, 3) = T(a);
  t.matrix()(1, 0) = st * ca;
  t.matrix()(1, 1) = ct * ca;
  t.matrix()(1, 2) = T(-sa);
  t.matrix()(1, 3) = T(-sa * d);
  t.matrix()(2, 0) = st * sa;
  t.matrix()(2, 1) = ct * sa;
  t.matrix()(2, 2) = T(ca);
  t.matrix()(2, 3) = T(ca * d);
  return t;
}

// Frame of joint `count` (1..7) in the base frame; count 0 is the base.
template <class T>
Eigen::Transform<T, 3, Eigen::Isometry> panda_joint_frame(const PandaModel& m, const T* q,
                                                          int count) {
  Eigen::Transform<T, 3, Eigen::Isometry> t = Eigen::Transform<T, 3, Eigen::Isometry>::Identity();
  for (int i = 0; i < count; ++i) t = t * dh_transform<T>(m.a_m[i], m.d_m[i], m.alpha_rad[i], q[i]);
  return t;
}

// The hand frame relative to joint 7's frame (flange offset, then the hand's yaw).
inline Eigen::Isometry3d panda_hand_in_joint7(const PandaModel& m) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translate(Eigen::Vector3d(0, 0, m.flange_d_m));
  t.rotate(Eigen::AngleAxisd(m.hand_yaw_rad, Eigen::Vector3d::UnitZ()));
  return t;
}

// Tool centre point in the base frame.
template <class T>
Eigen::Transform<T, 3, Eigen::Isometry> panda_tcp(const PandaModel& m, const T* q) {
  Eigen::Isometry3d hand_tcp = panda_hand_in_joint7(m);
  hand_tcp.translate(Eigen::Vector3d(0, 0, m.tcp_offset_m));
  return panda_joint_frame<T>(m, q, 7) * hand_tcp.cast<T>();
}

EFFLOW_EXPORT Eigen::Isometry3d panda_tcp_pose(const PandaModel& m, const Vector7d& q);

}  // namespace efflow::sim
