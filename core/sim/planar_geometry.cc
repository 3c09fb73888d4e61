#include "efflow/sim/planar_geometry.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace efflow::sim {

namespace {
double cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}
double signed_area(const std::vector<Eigen::Vector2d>& polygon) {
  double twice = 0;
  for (size_t i = 0; i < polygon.size(); ++i)
    twice += cross(polygon[i], polygon[(i + 1) % polygon.size()]);
  return 0.5 * twice;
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
  return std::abs(signed_area(polygon));
}

double convex_intersection_area(const std::vector<Eigen::Vector2d>& a,
                                const std::vector<Eigen::Vector2d>& b) {
  // Sutherland-Hodgman: clip `a` by each edge of `b` (counter-clockwise). Shapes that only
  // touch leave a polygon of zero area. (OpenCV's intersectConvexConvex was measured to
  // return a whole rectangle's area for two rectangles sharing an edge.)
  std::vector<Eigen::Vector2d> clip = b;
  if (signed_area(clip) < 0) std::reverse(clip.begin(), clip.end());
  std::vector<Eigen::Vector2d> out = a, in;
  for (size_t e = 0; e < clip.size() && !out.empty(); ++e) {
    const Eigen::Vector2d p = clip[e], q = clip[(e + 1) % clip.size()];
    const Eigen::Vector2d edge = q - p;
    auto side = [&](const Eigen::Vector2d& x) { return cross(edge, x - p); };  // >= 0 inside
    in.swap(out);
    out.clear();
    for (size_t i = 0; i < in.size(); ++i) {
      const Eigen::Vector2d& cur = in[i];
      const Eigen::Vector2d& next = in[(i + 1) % in.size()];
      const double sc = side(cur), sn = side(next);
      if (sc >= 0) out.push_back(cur);
      if ((sc >= 0) != (sn >= 0)) out.push_back(cur + (next - cur) * (sc / (sc - sn)));
    }
  }
  return out.size() < 3 ? 0.0 : std::abs(signed_area(out));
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
