// The scripted Push-T expert: a closed-loop pusher that plans one straight push at a time.
//
// Each plan predicts, for pushes at points sampled along the T's outline (straight into the
// edge or tilted by up to 0.25 rad), how the block would move under the quasi-static
// ellipsoidal limit-surface model of planar pushing (Lynch, Maekawa & Tanie 1992), with
// sticking or sliding point contact, and picks the push and its length that bring the block
// closest to the goal (position error plus a length times the heading error), discounted by
// how far the pusher must travel to get there. The pusher goes to the push's start (lifting
// over the block when the straight path would hit it), pushes, and plans again from the
// block's measured pose, so model errors are corrected by the next push.
// Multimodal: a random choice among nearly best pushes, random push speed, approach gap.
#pragma once

#include <deque>

#include "efflow/sim/planar_geometry.h"
#include "efflow/sim/task.h"
#include "efflow/tensor/tensor.h"

namespace efflow::tasks {

class PushTTask;

// One straight edge of the T's outline (block frame), with the room its ends leave for the
// pusher: at a concave corner the pusher stays a radius away.
struct Edge {
  Eigen::Vector2d a, b;
  double margin_a, margin_b;
  Eigen::Vector2d tangent() const { return (b - a).normalized(); }
  Eigen::Vector2d outward() const {  // the outline runs counter-clockwise
    const Eigen::Vector2d t = tangent();
    return {t.y(), -t.x()};
  }
};

// A short piece of the outline (block frame).
struct BoundaryPiece {
  Eigen::Vector2d point, outward;
  double length;
};

// The block's instantaneous motion per metre of pusher travel, in the block frame.
struct PlanarTwist {
  Eigen::Vector2d linear = Eigen::Vector2d::Zero();
  double angular = 0;
  bool sticking = true;
};

// Quasi-static push at `contact` (block frame, origin at the centre of mass) on an edge with
// inward normal `inward`, pusher moving with unit velocity `pusher_velocity` (block frame).
// `c` = max friction moment / max friction force of the support; `mu` = pusher friction.
PlanarTwist quasi_static_push(const Eigen::Vector2d& contact, const Eigen::Vector2d& inward,
                              const Eigen::Vector2d& pusher_velocity, double c, double mu);

// c of a uniformly supported shape: the mean distance of its area from the centre of mass.
double limit_surface_ratio(const sim::RectUnion& shape);

class PushTExpert : public Expert {
 public:
  explicit PushTExpert(uint64_t seed);
  std::vector<double> act(const Task& task) override;

 private:
  struct Waypoint {
    Eigen::Vector3d tip;  // pusher tip centre, world
    double speed_m_per_step;
    double tolerance_m;
  };
  // A push: the pusher centre where it meets the block, the direction, how far beyond.
  struct PushPlan {
    Eigen::Vector2d touch, direction;
    double length = 0;
    double score = 0;  // predicted error relative to now, plus the travel to get there
  };
  std::vector<PushPlan> candidate_pushes(const PushTTask& task, bool fine) const;
  void plan(const PushTTask& task);
  void queue_push(const PushTTask& task, const Eigen::Vector2d& start, const Eigen::Vector2d& end,
                  double push_speed);

  Rng rng_;
  sim::RectUnion shape_;
  double c_, area_;
  std::vector<Edge> edges_;
  std::vector<BoundaryPiece> boundary_;
  std::deque<Waypoint> waypoints_;
  bool started_ = false;
  Eigen::Vector3d command_ = Eigen::Vector3d::Zero();
  int waited_ = 0;
};

}  // namespace efflow::tasks
