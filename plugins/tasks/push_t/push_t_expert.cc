#include "push_t_expert.h"

#include <algorithm>
#include <cmath>

#include "efflow/sim/panda.h"
#include "efflow/sim/staged_expert.h"
#include "push_t_task.h"

namespace efflow::tasks {

namespace {

constexpr double kPusherRadius = sim::Panda::kPusherRadiusM;
constexpr double kLowTipZ = PushTTask::kPushingTipZ;
constexpr double kHighTipZ = 0.035;      // clears the 20 mm block
constexpr double kPusherFriction = 0.5;  // Bullet multiplies the two bodies' coefficients
constexpr double kHeadingLength = 0.05;  // m per rad in the pose error
constexpr double kTravelWeight = 0.3;    // relative error per metre of pusher travel
constexpr int kMaxPushSteps = 40;        // integration steps of a predicted push
// Coarse pushes (up to 80 mm) minimise the pose error; once the block covers most of the goal,
// fine ones (up to 20 mm, slower) minimise the uncovered area.
constexpr double kCoarseStepM = 0.002, kFineStepM = 0.0005, kFineFromCoverage = 0.7;
constexpr double kTravelSpeed = 0.015;              // m per control step (0.3 m/s)
constexpr double kWorkspace = 0.3;                  // |x|, |y| the pusher may use
constexpr double kGapMin = 0.006, kGapMax = 0.012;  // push starts this far from the block

double cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

std::vector<Edge> outline_edges() {
  const std::vector<Eigen::Vector2d> k = TBlock::keypoints();  // 8 corners, then the centre
  const std::vector<bool> concave = {false, false, true, false, false, true, false, false};
  std::vector<Edge> edges;
  for (int i = 0; i < 8; ++i) {
    const int j = (i + 1) % 8;
    auto margin = [&](int v) { return concave[v] ? kPusherRadius + 0.001 : 0.003; };
    edges.push_back({k[i], k[j], margin(i), margin(j)});
  }
  return edges;
}

double pose_error(const sim::Pose2& pose, const sim::Pose2& goal) {
  const double heading = sim::wrap_angle(pose.yaw - goal.yaw);
  return (pose.position - goal.position).squaredNorm() +
         kHeadingLength * kHeadingLength * heading * heading;
}

std::vector<BoundaryPiece> boundary_pieces(const std::vector<Edge>& edges, double spacing) {
  std::vector<BoundaryPiece> pieces;
  for (const Edge& e : edges) {
    const double len = (e.b - e.a).norm();
    const int n = std::max(1, static_cast<int>(std::ceil(len / spacing)));
    for (int i = 0; i < n; ++i)
      pieces.push_back({e.a + (e.b - e.a) * ((i + 0.5) / n), e.outward(), len / n});
  }
  return pieces;
}

// 1 - coverage to first order in the pose error: the area swept between the block's outline
// and the goal's, half of the symmetric difference, over the T's area. Unlike the pose error
// it weighs heading and position the way the success test does.
double uncovered_fraction(const std::vector<BoundaryPiece>& pieces, double area,
                          const sim::Pose2& pose, const sim::Pose2& goal) {
  double swept = 0;
  for (const BoundaryPiece& b : pieces)
    swept += std::abs((goal.apply(b.point) - pose.apply(b.point))
                          .dot(Eigen::Rotation2Dd(goal.yaw) * b.outward)) *
             b.length;
  return 0.5 * swept / area;
}

}  // namespace

PlanarTwist quasi_static_push(const Eigen::Vector2d& contact, const Eigen::Vector2d& inward,
                              const Eigen::Vector2d& v, double c, double mu) {
  const double c2 = c * c, px = contact.x(), py = contact.y();
  const double den = c2 + px * px + py * py;
  // Sticking: the contact point moves with the pusher (Lynch et al. 1992, eq. 9-10).
  PlanarTwist t;
  t.linear = Eigen::Vector2d((c2 + px * px) * v.x() + px * py * v.y(),
                             px * py * v.x() + (c2 + py * py) * v.y()) /
             den;
  t.angular = cross(contact, t.linear) / c2;
  // On the ellipsoidal limit surface the friction force is parallel to the linear velocity;
  // the contact sticks while that force lies inside the friction cone about the normal.
  const double half_cone = std::atan(mu);
  const double angle = std::atan2(cross(inward, t.linear), inward.dot(t.linear));
  if (std::abs(angle) <= half_cone) return t;
  // Sliding: the force is on the cone's edge; scale the twist so that the contact point's
  // normal velocity matches the pusher's.
  const Eigen::Vector2d f = Eigen::Rotation2Dd(angle > 0 ? half_cone : -half_cone) * inward;
  const double w = cross(contact, f) / c2;
  const Eigen::Vector2d point_velocity(f.x() - w * py, f.y() + w * px);
  const double scale = v.dot(inward) / point_velocity.dot(inward);
  t.linear = f * scale;
  t.angular = w * scale;
  t.sticking = false;
  return t;
}

double limit_surface_ratio(const sim::RectUnion& shape) {
  // Midpoint rule on a 1 mm grid.
  const double h = 0.001;
  double moment = 0, area = 0;
  for (const sim::Rect2& r : shape.rects) {
    const int nx = static_cast<int>(std::lround(2 * r.half_extents.x() / h));
    const int ny = static_cast<int>(std::lround(2 * r.half_extents.y() / h));
    for (int i = 0; i < nx; ++i)
      for (int j = 0; j < ny; ++j) {
        const Eigen::Vector2d p =
            r.centre - r.half_extents + Eigen::Vector2d((i + 0.5) * h, (j + 0.5) * h);
        moment += p.norm();
        area += 1;
      }
  }
  return moment / area;
}

PushTExpert::PushTExpert(uint64_t seed)
    : rng_(seed),
      shape_(TBlock::shape()),
      c_(limit_surface_ratio(shape_)),
      area_(shape_.area()),
      edges_(outline_edges()),
      boundary_(boundary_pieces(edges_, 0.002)) {}

namespace {

// Pushes the block from its pose with the pusher sticking to or sliding along `edge` at
// `contact`, moving along `direction` (world, fixed), and returns the number of integration
// steps after which `error` is lowest (0: no step improves on the present) and that error.
template <class ErrorFn>
std::pair<int, double> predict_push(const Edge& edge, Eigen::Vector2d contact,
                                    const Eigen::Vector2d& direction, sim::Pose2 pose, double c,
                                    double step, const ErrorFn& error) {
  const Eigen::Vector2d inward = -edge.outward(), tangent = edge.tangent();
  const double edge_length = (edge.b - edge.a).norm();
  double best = error(pose);
  int best_steps = 0;
  for (int k = 1; k <= kMaxPushSteps; ++k) {
    const Eigen::Vector2d v = Eigen::Rotation2Dd(-pose.yaw) * direction;
    const PlanarTwist twist = quasi_static_push(contact, inward, v, c, kPusherFriction);
    pose.position += Eigen::Rotation2Dd(pose.yaw) * twist.linear * step;
    pose.yaw += twist.angular * step;
    if (!twist.sticking) {  // the contact slips along the edge; stop where it runs out
      const Eigen::Vector2d point_velocity(twist.linear.x() - twist.angular * contact.y(),
                                           twist.linear.y() + twist.angular * contact.x());
      contact += tangent * tangent.dot(v - point_velocity) * step;
      const double t = (contact - edge.a).dot(tangent);
      if (t < edge.margin_a || t > edge_length - edge.margin_b) break;
    }
    const double e = error(pose);
    if (e < best) {
      best = e;
      best_steps = k;
    }
  }
  return {best_steps, best};
}

}  // namespace

std::vector<PushTExpert::PushPlan> PushTExpert::candidate_pushes(const PushTTask& task,
                                                                 bool fine) const {
  const sim::Pose2 block = task.block_pose(), goal = task.goal_pose();
  const Eigen::Vector2d tip = task.pusher_tip().head<2>();
  const double step = fine ? kFineStepM : kCoarseStepM;
  auto error = [&](const sim::Pose2& pose) {
    return fine ? uncovered_fraction(boundary_, area_, pose, goal) : pose_error(pose, goal);
  };
  const double now = error(block);
  std::vector<PushPlan> plans;
  for (const Edge& edge : edges_) {
    const double usable = (edge.b - edge.a).norm() - edge.margin_a - edge.margin_b;
    if (usable < 0) continue;
    const int samples = 1 + static_cast<int>(usable / 0.004);  // a contact every 4 mm
    const Eigen::Vector2d inward = -edge.outward();
    for (int s = 0; s < samples; ++s) {
      const double along =
          edge.margin_a + (samples == 1 ? 0.5 * usable : usable * s / (samples - 1));
      const Eigen::Vector2d contact = edge.a + along * edge.tangent();
      for (double tilt : {-0.25, 0.0, 0.25}) {
        PushPlan p;
        p.direction = Eigen::Rotation2Dd(block.yaw + tilt) * inward;
        p.touch = block.apply(contact - inward * kPusherRadius);
        // The pusher comes down beside the block and meets it first at `contact`.
        if (sim::distance_to(shape_, block, p.touch - p.direction * kGapMax) <
                kPusherRadius + 0.002 ||
            sim::distance_to(shape_, block, p.touch - p.direction * 0.002) < kPusherRadius + 0.0005)
          continue;
        const auto [steps, predicted] =
            predict_push(edge, contact, p.direction, block, c_, step, error);
        if (steps == 0) continue;
        p.length = steps * step;
        const Eigen::Vector2d end = p.touch + p.direction * p.length;
        if (p.touch.cwiseAbs().maxCoeff() > kWorkspace || end.cwiseAbs().maxCoeff() > kWorkspace)
          continue;
        p.score = predicted / now + kTravelWeight * (p.touch - tip).norm();
        plans.push_back(p);
      }
    }
  }
  return plans;
}

void PushTExpert::plan(const PushTTask& task) {
  const bool fine = task.coverage() > kFineFromCoverage;
  const std::vector<PushPlan> plans = candidate_pushes(task, fine);
  const double gap = sim::uniform(rng_, kGapMin, kGapMax);
  Eigen::Vector2d start, end;
  if (plans.empty()) {
    // Nothing predicted to help (rare: the block against the workspace edge): nudge the block
    // through its centre towards the goal.
    const sim::Pose2 block = task.block_pose();
    const Eigen::Vector2d dir = (task.goal_pose().position - block.position).normalized();
    start = block.position - dir * 0.12;
    end = block.position - dir * 0.06;
  } else {
    // A random one among the nearly best: demonstrations differ in where and how they push.
    double best = plans[0].score;
    for (const PushPlan& p : plans) best = std::min(best, p.score);
    std::vector<const PushPlan*> near;
    for (const PushPlan& p : plans)
      if (p.score <= best + 0.02) near.push_back(&p);
    const PushPlan& p =
        *near[std::min(near.size() - 1, static_cast<size_t>(rng_.uniform() * near.size()))];
    start = p.touch - p.direction * gap;
    end = p.touch + p.direction * p.length;
  }
  const double push_speed =
      fine ? sim::uniform(rng_, 0.0015, 0.0025) : sim::uniform(rng_, 0.003, 0.005);
  queue_push(task, start, end, push_speed);
}

void PushTExpert::queue_push(const PushTTask& task, const Eigen::Vector2d& start,
                             const Eigen::Vector2d& end, double push_speed) {
  // Go there straight and low when the way is clear of the block, else over it.
  const Eigen::Vector3d tip = task.pusher_tip();
  const sim::Pose2 block = task.block_pose();
  const Eigen::Vector2d from = tip.head<2>();
  bool clear = tip.z() < kLowTipZ + 0.01;
  for (int k = 0; clear && k <= 20; ++k)
    clear =
        sim::distance_to(shape_, block, from + (start - from) * (k / 20.0)) > kPusherRadius + 0.003;
  if (!clear) {
    waypoints_.push_back({{from.x(), from.y(), std::max(kHighTipZ, tip.z())}, kTravelSpeed, 0.01});
    waypoints_.push_back({{start.x(), start.y(), kHighTipZ}, kTravelSpeed, 0.006});
  }
  waypoints_.push_back({{start.x(), start.y(), kLowTipZ}, kTravelSpeed, 0.003});
  // The push ends only once the tip is there: a lagging tip would stop short of the block.
  waypoints_.push_back({{end.x(), end.y(), kLowTipZ}, push_speed, 0.0005});
  const Eigen::Vector2d back = end - (end - start).normalized() * 0.004;  // off the block
  waypoints_.push_back({{back.x(), back.y(), kLowTipZ}, push_speed, 0.004});
}

std::vector<double> PushTExpert::act(const Task& task) {
  const auto& push_t = dynamic_cast<const PushTTask&>(task);
  const Eigen::Vector3d tip = push_t.pusher_tip();
  if (!started_) {
    command_ = tip;
    started_ = true;
  }
  if (waypoints_.empty()) plan(push_t);
  const Waypoint& w = waypoints_.front();
  const Eigen::Vector3d to_go = w.tip - command_;
  command_ += to_go.norm() <= w.speed_m_per_step ? to_go : to_go.normalized() * w.speed_m_per_step;
  if ((command_ - w.tip).norm() < 1e-9 &&
      ((tip - w.tip).norm() < w.tolerance_m || ++waited_ > 15)) {
    waypoints_.pop_front();
    waited_ = 0;
  }
  const Eigen::Vector3d tcp = command_ + Eigen::Vector3d(0, 0, sim::Panda::kPusherTipBelowTcpM);
  std::vector<double> action(7);
  sim::pose_to_action(sim::top_down_pose(tcp, sim::rest_tool_yaw()), 1.0, action.data());
  return action;
}

}  // namespace efflow::tasks
