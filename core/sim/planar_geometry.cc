#include "efflow/sim/planar_geometry.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>

namespace efflow::sim {

namespace {
std::vector<cv::Point2f> to_cv(const std::vector<Eigen::Vector2d>& polygon) {
  // Millimetres: OpenCV clips in float, and metre-sized coordinates would lose digits in the
  // areas (1e-6 m^2) of a few-centimetre shape.
  std::vector<cv::Point2f> out;
  out.reserve(polygon.size());
  for (const auto& p : polygon)
    out.emplace_back(static_cast<float>(p.x() * 1e3), static_cast<float>(p.y() * 1e3));
  return out;
}
}  // namespace

double RectUnion::area() const {
  double a = 0;
  for (const Rect2& r : rects) a += 4 * r.half_extents.x() * r.half_extents.y();
  return a;
}

std::vector<Eigen::Vector2d> RectUnion::corners(size_t i, const Pose2& pose) const {
  const Rect2& r = rects.at(i);
  const Eigen::Vector2d h = r.half_extents;
  return {pose.apply(r.centre + Eigen::Vector2d(-h.x(), -h.y())),
          pose.apply(r.centre + Eigen::Vector2d(h.x(), -h.y())),
          pose.apply(r.centre + Eigen::Vector2d(h.x(), h.y())),
          pose.apply(r.centre + Eigen::Vector2d(-h.x(), h.y()))};
}

double convex_polygon_area(const std::vector<Eigen::Vector2d>& polygon) {
  double twice = 0;
  for (size_t i = 0; i < polygon.size(); ++i) {
    const Eigen::Vector2d& a = polygon[i];
    const Eigen::Vector2d& b = polygon[(i + 1) % polygon.size()];
    twice += a.x() * b.y() - a.y() * b.x();
  }
  return 0.5 * std::abs(twice);
}

double convex_intersection_area(const std::vector<Eigen::Vector2d>& a,
                                const std::vector<Eigen::Vector2d>& b) {
  std::vector<cv::Point2f> clipped;
  const float area_mm2 = cv::intersectConvexConvex(to_cv(a), to_cv(b), clipped, true);
  return std::max(0.0f, area_mm2) * 1e-6;
}

double intersection_area(const RectUnion& shape, const Pose2& pose_a, const Pose2& pose_b) {
  double total = 0;
  for (size_t i = 0; i < shape.rects.size(); ++i)
    for (size_t j = 0; j < shape.rects.size(); ++j)
      total += convex_intersection_area(shape.corners(i, pose_a), shape.corners(j, pose_b));
  return total;
}

double distance_to(const RectUnion& shape, const Pose2& pose, const Eigen::Vector2d& point) {
  const Eigen::Vector2d local = pose.inverse_apply(point);
  double best = std::numeric_limits<double>::infinity();
  for (const Rect2& r : shape.rects) {
    const Eigen::Vector2d d = ((local - r.centre).cwiseAbs() - r.half_extents).cwiseMax(0.0);
    best = std::min(best, d.norm());
  }
  return best;
}

}  // namespace efflow::sim
