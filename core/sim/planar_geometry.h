// Planar shapes for tasks that are scored in the table plane (push_t): oriented rectangles,
// shapes made of disjoint rectangles, their areas and the area of their intersection
// (convex polygon clipping), and the distance from a point to a shape.
//
// Depends on: Eigen only.
#pragma once

#include <Eigen/Geometry>
#include <vector>

#include "efflow_export.h"

namespace efflow::sim {

// A planar rigid transform: position and heading (rad).
struct Pose2 {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();
  double yaw = 0;
  Eigen::Vector2d apply(const Eigen::Vector2d& p) const {
    return position + Eigen::Rotation2Dd(yaw) * p;
  }
  Eigen::Vector2d inverse_apply(const Eigen::Vector2d& p) const {
    return Eigen::Rotation2Dd(-yaw) * (p - position);
  }
};

// An axis-aligned rectangle in its shape's frame.
struct Rect2 {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  Eigen::Vector2d half_extents = Eigen::Vector2d::Zero();
};

// A shape made of rectangles that do not overlap each other (a T is a bar and a stem).
struct EFFLOW_EXPORT RectUnion {
  std::vector<Rect2> rects;
  double area() const;
  // The four corners of rect `i` placed at `pose`, counter-clockwise.
  std::vector<Eigen::Vector2d> corners(size_t i, const Pose2& pose) const;
};

// Area of a convex polygon (vertices in order, either orientation).
EFFLOW_EXPORT double convex_polygon_area(const std::vector<Eigen::Vector2d>& polygon);
// Area of the intersection of two convex polygons.
EFFLOW_EXPORT double convex_intersection_area(const std::vector<Eigen::Vector2d>& a,
                                              const std::vector<Eigen::Vector2d>& b);
// Area of (shape at pose_a) intersected with (shape at pose_b): the rectangles are disjoint,
// so it is the sum over pairs of rectangles.
EFFLOW_EXPORT double intersection_area(const RectUnion& shape, const Pose2& pose_a,
                                       const Pose2& pose_b);
// Distance from a point (world) to the shape placed at `pose`; 0 inside.
EFFLOW_EXPORT double distance_to(const RectUnion& shape, const Pose2& pose,
                                 const Eigen::Vector2d& point);

}  // namespace efflow::sim
