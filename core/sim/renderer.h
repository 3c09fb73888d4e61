// efflow's own z-buffered rasteriser: boxes, cylinders and triangle meshes with flat Lambert
// shading, perspective or orthographic cameras. Debian's Bullet has no renderer, and tasks need
// thousands of 84x84 frames per second on a CPU core, which a tiny dedicated rasteriser gives
// (why it is hand-written: third_party_notes.md). OpenCV is used only to encode the result.
//
// Depends on: world.h (RenderItem), task.h (Image), Eigen.
#pragma once

#include <Eigen/Geometry>
#include <set>
#include <string>
#include <vector>

#include "efflow/sim/task.h"
#include "efflow/sim/world.h"
#include "efflow_export.h"

namespace efflow::sim {

// Camera frame as in OpenCV: x right, y down, z forward (the viewing direction).
struct Camera {
  Eigen::Isometry3d camera_to_world = Eigen::Isometry3d::Identity();
  bool orthographic = false;
  double fov_y_rad = 0.8;            // perspective
  double ortho_half_height_m = 0.4;  // orthographic: half the visible height
  double near_m = 0.01, far_m = 10.0;
  Eigen::Vector3f background{0.55f, 0.6f, 0.68f};
  std::set<RenderLayer> hidden_layers;
};

// A camera at `eye` looking at `target`, with world +z roughly up in the image.
EFFLOW_EXPORT Camera look_at_camera(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                                    double fov_y_rad);

class EFFLOW_EXPORT Rasterizer {
 public:
  Rasterizer();
  Image render(const std::vector<RenderItem>& items, const Camera& camera, int width,
               int height) const;

 private:
  struct Mesh {
    std::vector<Eigen::Vector3f> vertices;
    std::vector<Eigen::Vector3i> triangles;
  };
  Mesh unit_box_;       // [-1, 1]^3, scaled per item
  Mesh unit_cylinder_;  // radius 1, z in [-1, 1]
  mutable std::vector<float> depth_;
};

// Side-by-side composition (images of equal height).
EFFLOW_EXPORT Image hconcat(const std::vector<Image>& images);
// Writes `text` in the top-left corner of `image` (white on a dark box, scaled to the image's
// width), e.g. a camera's name on its view in a video.
EFFLOW_EXPORT void draw_label(Image& image, const std::string& text);
// PNG through OpenCV; UserError naming the path when it cannot be written.
EFFLOW_EXPORT void write_png(const Image& image, const std::string& path);

// MP4 video (OpenCV VideoWriter, mp4v) of equally sized frames. Written to a temporary file
// beside `path` that close() renames over it: a writer destroyed without close() (an error, a
// signal) removes its temporary file and leaves an existing video at `path` as it was.
class EFFLOW_EXPORT VideoWriter {
 public:
  VideoWriter(const std::string& path, int width, int height, double fps);
  ~VideoWriter();
  void write(const Image& frame);
  // Finishes the file and moves it to `path`; UserError naming it when it cannot.
  void close();
  // As close(), to `path` in place of the constructor's (beside it: a name known only at the
  // end, such as an episode's outcome).
  void close(const std::string& path);

 private:
  struct Impl;
  Impl* impl_;
  std::string path_;
};

}  // namespace efflow::sim
