// Helpers for the per-task tests: run a task's scripted expert for an episode, and check that
// a rotated reset rotates the scene, in the observations (each as its declared symmetry says)
// and in the bird's-eye view.
#pragma once

#include <gtest/gtest.h>

#include <cmath>

#include "efflow/sim/tabletop_task.h"
#include "efflow/train/data_source.h"

namespace efflow::sim::testing {

struct EpisodeResult {
  bool success = false;
  int steps = 0;
  std::vector<std::vector<double>> actions;
};

inline EpisodeResult run_expert(Task& task, uint64_t seed, const std::string& variant,
                                double rotation = 0.0, uint64_t expert_seed = 0) {
  task.reset(seed, variant, rotation);
  std::unique_ptr<Expert> expert = task.make_expert(expert_seed ? expert_seed : seed + 1000);
  EpisodeResult r;
  for (int t = 0; t < task.horizon(); ++t) {
    r.actions.push_back(expert->act(task));
    task.step(r.actions.back());
    r.steps = t + 1;
    if (task.success()) {
      r.success = true;
      break;
    }
  }
  return r;
}

// Every observed object position is the unrotated one turned by `angle` about z.
inline void expect_rotated_reset(Task& task, const std::string& variant, double angle) {
  task.reset(7, variant, 0.0);
  const ObservationDict plain = task.observe(false);
  task.reset(7, variant, angle);
  const ObservationDict turned = task.observe(false);
  const Eigen::Matrix3d rz = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  int checked = 0;
  for (const auto& [key, value] : plain) {
    if (key.rfind("robot0_", 0) == 0 || key.size() < 4 || key.substr(key.size() - 4) != "_pos")
      continue;
    const Eigen::Vector3d p(value.f32[0], value.f32[1], value.f32[2]);
    const auto& q = turned.at(key).f32;
    EXPECT_LT((rz * p - Eigen::Vector3d(q[0], q[1], q[2])).norm(), 1e-5) << key;
    ++checked;
  }
  EXPECT_GT(checked, 0);
  // The arm either starts at its rest posture whatever the scene's rotation, or (push_t) its
  // tool starts at a place in the scene, which then turns with it.
  const auto& e0 = plain.at("robot0_eef_pos").f32;
  const auto& e1 = turned.at("robot0_eef_pos").f32;
  const Eigen::Vector3d eef_turned = rz * Eigen::Vector3d(e0[0], e0[1], e0[2]);
  if ((eef_turned - Eigen::Vector3d(e1[0], e1[1], e1[2])).norm() > 1e-3) {
    EXPECT_EQ(plain.at("robot0_joint_pos").f32, turned.at("robot0_joint_pos").f32);
  }
}

// Every low-dim observation has a declared symmetry and every declared key is observed, with the
// shape its symmetry expects. The declaration is read before the first reset too, since the
// trainer types a dataset's keys with a task that has never been reset.
inline void expect_declared_symmetries(Task& task, const std::string& variant) {
  const std::map<std::string, ObservationSymmetry> before_reset = task.observation_symmetry();
  task.reset(3, variant, 0.0);
  const std::map<std::string, ObservationSymmetry> declared = task.observation_symmetry();
  EXPECT_EQ(before_reset, declared);
  const ObservationDict obs = task.observe(false);
  for (const auto& [key, value] : obs) {
    EXPECT_FALSE(value.is_image()) << key;
    EXPECT_TRUE(declared.contains(key)) << task.name() << ": '" << key << "' has no symmetry";
  }
  for (const auto& [key, symmetry] : declared) {
    SCOPED_TRACE(task.name() + " " + key);
    const auto it = obs.find(key);
    if (it == obs.end()) {
      ADD_FAILURE() << "declared but not observed";
      continue;
    }
    const Shape& shape = it->second.shape;
    int64_t numel = 1;
    for (int64_t d : shape) numel *= d;
    EXPECT_EQ(static_cast<int64_t>(it->second.f32.size()), numel);
    switch (symmetry) {
      case ObservationSymmetry::kPosition:
        EXPECT_EQ(shape, (Shape{3}));
        break;
      case ObservationSymmetry::kQuaternion:
        EXPECT_EQ(shape, (Shape{4}));
        break;
      case ObservationSymmetry::kPlanarPoints:
        EXPECT_TRUE(shape.size() == 2 && shape[0] >= 1 && shape[1] == 2)
            << "shape of " << shape.size() << " dims";
        break;
      case ObservationSymmetry::kInvariant:
      case ObservationSymmetry::kNotEquivariant:
        EXPECT_GE(numel, 1);
        break;
    }
    EXPECT_NO_THROW(observation_feature(key, symmetry, shape));
  }
}

// reset(seed, variant, angle) against reset(seed, variant, 0): every observation of a scene
// body (robot0_* keys are the arm, whose base does not turn) turns as its symmetry says, by hand
// (positions, points, the orientation's matrix) and as the feature the policy sees
// (convert_observation) transformed by observation_feature()'s layout.
inline void expect_observations_turn_as_declared(Task& task, const std::string& variant,
                                                 double angle, uint64_t seed = 7) {
  constexpr double kTol = 1e-5;
  task.reset(seed, variant, 0.0);
  const ObservationDict plain = task.observe(false);
  task.reset(seed, variant, angle);
  const ObservationDict turned = task.observe(false);
  const double c = std::cos(angle), s = std::sin(angle);
  const Eigen::Matrix3d rz = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  std::map<ObservationSymmetry, int> checked;
  for (const auto& [key, symmetry] : task.observation_symmetry()) {
    if (key.rfind("robot0_", 0) == 0 || symmetry == ObservationSymmetry::kNotEquivariant) continue;
    SCOPED_TRACE(task.name() + " " + variant + " " + key + " angle " + std::to_string(angle));
    ASSERT_TRUE(plain.contains(key) && turned.contains(key));
    const std::vector<float>& a = plain.at(key).f32;
    const std::vector<float>& b = turned.at(key).f32;
    ASSERT_EQ(a.size(), b.size());
    switch (symmetry) {
      case ObservationSymmetry::kPosition:
        ASSERT_EQ(a.size(), 3u);
        EXPECT_NEAR(b[0], c * a[0] - s * a[1], kTol);
        EXPECT_NEAR(b[1], s * a[0] + c * a[1], kTol);
        EXPECT_NEAR(b[2], a[2], kTol);
        break;
      case ObservationSymmetry::kPlanarPoints:
        ASSERT_EQ(a.size() % 2, 0u);
        for (size_t i = 0; i < a.size(); i += 2) {
          EXPECT_NEAR(b[i], c * a[i] - s * a[i + 1], kTol) << "point " << i / 2;
          EXPECT_NEAR(b[i + 1], s * a[i] + c * a[i + 1], kTol) << "point " << i / 2;
        }
        break;
      case ObservationSymmetry::kQuaternion: {
        ASSERT_EQ(a.size(), 4u);
        // Matrices, not quaternions: q and -q are one orientation.
        const Eigen::Matrix3d ra = Eigen::Quaterniond(a[3], a[0], a[1], a[2]).toRotationMatrix();
        const Eigen::Matrix3d rb = Eigen::Quaterniond(b[3], b[0], b[1], b[2]).toRotationMatrix();
        EXPECT_LT((rz * ra - rb).cwiseAbs().maxCoeff(), kTol);
        break;
      }
      case ObservationSymmetry::kInvariant:
        for (size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(b[i], a[i], kTol) << i;
        break;
      case ObservationSymmetry::kNotEquivariant:
        break;
    }
    const ObservationFeature f = observation_feature(key, symmetry, plain.at(key).shape);
    ASSERT_EQ(f.layout.dim(), f.feature_size());
    std::vector<float> fa(f.feature_size()), fb(f.feature_size());
    convert_observation(f, a, fa.data());
    convert_observation(f, b, fb.data());
    std::vector<double> expected(fa.begin(), fa.end());
    for (const auto& [i, j] : f.layout.vectors) {
      expected[i] = c * fa[i] - s * fa[j];
      expected[j] = s * fa[i] + c * fa[j];
    }
    for (int64_t i = 0; i < f.feature_size(); ++i)
      EXPECT_NEAR(fb[i], expected[i], kTol) << "feature value " << i;
    ++checked[symmetry];
  }
  // Every Bullet task observes at least one object's position and orientation.
  EXPECT_GT(checked[ObservationSymmetry::kPosition], 0) << task.name();
  EXPECT_GT(checked[ObservationSymmetry::kQuaternion], 0) << task.name();
}

struct BirdviewComparison {
  int differ = 0;           // pixels that differ from the unrotated image turned by the angle
  int differ_unturned = 0;  // ... from the unrotated image as it is
  int foreground = 0;       // pixels of the turned image that show something on the table
};

// Renders the bird's-eye view of seed 7 unrotated and turned by `angle`, and compares each
// pixel of the turned image with the pixel of the unrotated one that the inverse rotation
// about the image centre brings it to (nearest pixel; image right is world -y, down is -x).
inline BirdviewComparison compare_rotated_birdview(Task& task, const std::string& variant,
                                                   double angle, int n = 168) {
  task.reset(7, variant, 0.0);
  const Image plain = task.render("birdview", n, n);
  task.reset(7, variant, angle);
  const Image turned = task.render("birdview", n, n);
  auto at = [n](const Image& im, int x, int y) { return &im.rgb[3 * (y * n + x)]; };
  auto same = [](const uint8_t* a, const uint8_t* b) {
    return a[0] == b[0] && a[1] == b[1] && a[2] == b[2];
  };
  const uint8_t* background = at(turned, 0, 0);  // a corner shows the table
  const double c = std::cos(angle), s = std::sin(angle);
  BirdviewComparison r;
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      // Image coordinates about the centre to world (units of pixels), turned back by -angle.
      const double u = x + 0.5 - 0.5 * n, v = y + 0.5 - 0.5 * n;
      const double wx = -v, wy = -u;
      const double bx = c * wx + s * wy, by = -s * wx + c * wy;
      const int px = static_cast<int>(std::floor(-by + 0.5 * n));
      const int py = static_cast<int>(std::floor(-bx + 0.5 * n));
      if (px < 0 || py < 0 || px >= n || py >= n) continue;
      const uint8_t* here = at(turned, x, y);
      r.foreground += !same(here, background);
      r.differ += !same(here, at(plain, px, py));
      r.differ_unturned += !same(here, at(plain, x, y));
    }
  return r;
}

}  // namespace efflow::sim::testing
