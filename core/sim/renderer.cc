#include "efflow/sim/renderer.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "efflow/base/error.h"

namespace efflow::sim {

namespace {

constexpr int kCylinderSegments = 16;

}  // namespace

Camera look_at_camera(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, double fov_y_rad) {
  Camera c;
  const Eigen::Vector3d z = (target - eye).normalized();
  Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ());
  if (x.norm() < 1e-9) x = Eigen::Vector3d::UnitY();
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  c.camera_to_world.linear().col(0) = x;
  c.camera_to_world.linear().col(1) = y;
  c.camera_to_world.linear().col(2) = z;
  c.camera_to_world.translation() = eye;
  c.fov_y_rad = fov_y_rad;
  return c;
}

Rasterizer::Rasterizer() {
  for (int i = 0; i < 8; ++i)
    unit_box_.vertices.emplace_back(i & 1 ? 1.f : -1.f, i & 2 ? 1.f : -1.f, i & 4 ? 1.f : -1.f);
  // Faces as quads (counter-clockwise seen from outside), split into triangles.
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    unit_box_.triangles.emplace_back(q[0], q[1], q[2]);
    unit_box_.triangles.emplace_back(q[0], q[2], q[3]);
  }
  const int n = kCylinderSegments;
  for (int i = 0; i < n; ++i) {
    const float a = 2.f * static_cast<float>(M_PI) * i / n;
    unit_cylinder_.vertices.emplace_back(std::cos(a), std::sin(a), -1.f);
    unit_cylinder_.vertices.emplace_back(std::cos(a), std::sin(a), 1.f);
  }
  unit_cylinder_.vertices.emplace_back(0.f, 0.f, -1.f);  // 2n
  unit_cylinder_.vertices.emplace_back(0.f, 0.f, 1.f);   // 2n + 1
  for (int i = 0; i < n; ++i) {
    const int j = (i + 1) % n;
    unit_cylinder_.triangles.emplace_back(2 * i, 2 * j, 2 * j + 1);
    unit_cylinder_.triangles.emplace_back(2 * i, 2 * j + 1, 2 * i + 1);
    unit_cylinder_.triangles.emplace_back(2 * n, 2 * j, 2 * i);
    unit_cylinder_.triangles.emplace_back(2 * n + 1, 2 * i + 1, 2 * j + 1);
  }
}

Image Rasterizer::render(const std::vector<RenderItem>& items, const Camera& camera, int width,
                         int height) const {
  EFFLOW_CHECK(width > 0 && height > 0) << "image size " << width << "x" << height;
  Image image;
  image.width = width;
  image.height = height;
  image.rgb.resize(static_cast<size_t>(width) * height * 3);
  for (size_t p = 0; p < image.rgb.size(); p += 3)
    for (int c = 0; c < 3; ++c)
      image.rgb[p + c] = static_cast<uint8_t>(std::clamp(camera.background(c), 0.f, 1.f) * 255.f);
  depth_.assign(static_cast<size_t>(width) * height, std::numeric_limits<float>::infinity());

  const Eigen::Isometry3d world_to_camera = camera.camera_to_world.inverse();
  // Pixel (u, v) of a camera-frame point: principal point at the image centre, so an
  // orthographic top-down view rotates exactly about its centre.
  const float f = camera.orthographic
                      ? static_cast<float>(0.5 * height / camera.ortho_half_height_m)
                      : static_cast<float>(0.5 * height / std::tan(0.5 * camera.fov_y_rad));
  const float cx = 0.5f * width, cy = 0.5f * height;
  const Eigen::Vector3f light_dir = Eigen::Vector3f(0.3f, 0.2f, 1.0f).normalized();
  const Eigen::Matrix3f cam_rot = world_to_camera.linear().cast<float>();
  const Eigen::Vector3f cam_t = world_to_camera.translation().cast<float>();

  std::vector<Eigen::Vector3f> cam_pts;
  std::vector<Eigen::Vector3f> world_pts;
  for (const RenderItem& item : items) {
    if (camera.hidden_layers.count(item.layer)) continue;
    const RenderShape& s = *item.shape;
    const Mesh* mesh = nullptr;
    Mesh custom;
    Eigen::Vector3f scale(1, 1, 1);
    if (s.kind == RenderShape::Kind::kBox) {
      mesh = &unit_box_;
      scale = s.half_extents.cast<float>();
    } else if (s.kind == RenderShape::Kind::kCylinder) {
      mesh = &unit_cylinder_;
      scale = Eigen::Vector3f(s.radius_m, s.radius_m, s.half_height_m);
    } else {
      custom.vertices = s.mesh_vertices;
      custom.triangles = s.mesh_triangles;
      mesh = &custom;
    }
    const Eigen::Matrix3f rot = item.world.linear().cast<float>();
    const Eigen::Vector3f trans = item.world.translation().cast<float>();
    world_pts.resize(mesh->vertices.size());
    cam_pts.resize(mesh->vertices.size());
    for (size_t i = 0; i < mesh->vertices.size(); ++i) {
      world_pts[i] = rot * mesh->vertices[i].cwiseProduct(scale) + trans;
      cam_pts[i] = cam_rot * world_pts[i] + cam_t;
    }
    for (const Eigen::Vector3i& tri : mesh->triangles) {
      const Eigen::Vector3f &w0 = world_pts[tri(0)], &w1 = world_pts[tri(1)],
                            &w2 = world_pts[tri(2)];
      Eigen::Vector3f normal = (w1 - w0).cross(w2 - w0);
      const float nn = normal.norm();
      if (nn < 1e-12f) continue;
      normal /= nn;
      const Eigen::Vector3f &c0 = cam_pts[tri(0)], &c1 = cam_pts[tri(1)], &c2 = cam_pts[tri(2)];
      if (c0.z() < camera.near_m || c1.z() < camera.near_m || c2.z() < camera.near_m) continue;
      float u[3], v[3], z[3];
      const Eigen::Vector3f* cs[3] = {&c0, &c1, &c2};
      for (int k = 0; k < 3; ++k) {
        const float inv = camera.orthographic ? 1.f : 1.f / cs[k]->z();
        u[k] = cx + f * cs[k]->x() * inv;
        v[k] = cy + f * cs[k]->y() * inv;
        z[k] = cs[k]->z();
      }
      const float area = (u[1] - u[0]) * (v[2] - v[0]) - (v[1] - v[0]) * (u[2] - u[0]);
      if (std::abs(area) < 1e-9f) continue;
      // Two-sided lighting, so meshes of either winding shade the same.
      const float shade = 0.35f + 0.65f * std::abs(normal.dot(light_dir));
      uint8_t rgb[3];
      for (int c = 0; c < 3; ++c)
        rgb[c] = static_cast<uint8_t>(std::clamp(s.color(c) * shade, 0.f, 1.f) * 255.f);
      const int x0 = std::max(0, static_cast<int>(std::floor(std::min({u[0], u[1], u[2]}))));
      const int x1 = std::min(width - 1, static_cast<int>(std::ceil(std::max({u[0], u[1], u[2]}))));
      const int y0 = std::max(0, static_cast<int>(std::floor(std::min({v[0], v[1], v[2]}))));
      const int y1 =
          std::min(height - 1, static_cast<int>(std::ceil(std::max({v[0], v[1], v[2]}))));
      const float inv_area = 1.f / area;
      for (int py = y0; py <= y1; ++py) {
        const float sy = py + 0.5f;
        for (int px = x0; px <= x1; ++px) {
          const float sx = px + 0.5f;
          float b0 = ((u[1] - sx) * (v[2] - sy) - (v[1] - sy) * (u[2] - sx)) * inv_area;
          float b1 = ((u[2] - sx) * (v[0] - sy) - (v[2] - sy) * (u[0] - sx)) * inv_area;
          float b2 = 1.f - b0 - b1;
          if (b0 < 0 || b1 < 0 || b2 < 0) continue;
          // Perspective-correct depth is 1 / interpolated (1 / z); orthographic is linear.
          float depth;
          if (camera.orthographic) {
            depth = b0 * z[0] + b1 * z[1] + b2 * z[2];
          } else {
            depth = 1.f / (b0 / z[0] + b1 / z[1] + b2 / z[2]);
          }
          float& d = depth_[static_cast<size_t>(py) * width + px];
          if (depth >= d) continue;
          d = depth;
          uint8_t* out = &image.rgb[(static_cast<size_t>(py) * width + px) * 3];
          out[0] = rgb[0];
          out[1] = rgb[1];
          out[2] = rgb[2];
        }
      }
    }
  }
  return image;
}

Image hconcat(const std::vector<Image>& images) {
  EFFLOW_CHECK(!images.empty()) << "nothing to concatenate";
  Image out;
  out.height = images[0].height;
  for (const Image& im : images) {
    EFFLOW_CHECK(im.height == out.height) << "heights differ";
    out.width += im.width;
  }
  out.rgb.resize(static_cast<size_t>(out.width) * out.height * 3);
  int x_offset = 0;
  for (const Image& im : images) {
    for (int y = 0; y < im.height; ++y)
      std::copy_n(&im.rgb[static_cast<size_t>(y) * im.width * 3], im.width * 3,
                  &out.rgb[(static_cast<size_t>(y) * out.width + x_offset) * 3]);
    x_offset += im.width;
  }
  return out;
}

void draw_label(Image& image, const std::string& text) {
  if (image.width <= 0 || image.height <= 0 || text.empty()) return;
  cv::Mat rgb(image.height, image.width, CV_8UC3, image.rgb.data());
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  int baseline = 0;
  // A third of the height of a 320-pixel view, smaller when the name would not fit the width.
  const int pad = std::max(2, image.width / 100);
  const double unit_width = cv::getTextSize(text, font, 1.0, 1, &baseline).width;
  const double scale =
      std::min(std::max(0.3, image.width / 320.0), (image.width - 2.0 * pad) / unit_width);
  const int thickness = std::max(1, static_cast<int>(std::lround(scale)));
  const cv::Size size = cv::getTextSize(text, font, scale, thickness, &baseline);
  cv::rectangle(rgb,
                cv::Rect(0, 0, std::min(image.width, size.width + 2 * pad),
                         std::min(image.height, size.height + baseline + 2 * pad)),
                cv::Scalar(20, 20, 20), cv::FILLED);
  cv::putText(rgb, text, cv::Point(pad, pad + size.height), font, scale, cv::Scalar(255, 255, 255),
              thickness, cv::LINE_AA);
}

namespace {
cv::Mat to_bgr(const Image& image) {
  cv::Mat rgb(image.height, image.width, CV_8UC3, const_cast<uint8_t*>(image.rgb.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  return bgr;
}
}  // namespace

void write_png(const Image& image, const std::string& path) {
  bool ok = false;
  try {
    ok = cv::imwrite(path, to_bgr(image));
  } catch (const cv::Exception& e) {
    throw UserError("cannot write image '" + path + "': " + e.what());
  }
  if (!ok) throw UserError("cannot write image '" + path + "' (is the folder writable?)");
}

struct VideoWriter::Impl {
  cv::VideoWriter writer;
  int width, height;
  std::string temp;  // written until close(), then renamed to the video's path
};

namespace {

// Beside the video, with the same extension (OpenCV picks the container by it), hidden and
// named as temporary.
std::string temp_video_path(const std::string& path) {
  const std::filesystem::path video(path);
  std::string name = ".";
  name.append(video.stem().string()).append(".tmp-").append(std::to_string(::getpid()));
  name.append(video.extension().string());
  return (video.parent_path() / name).string();
}

}  // namespace

VideoWriter::VideoWriter(const std::string& path, int width, int height, double fps)
    : impl_(new Impl), path_(path) {
  impl_->width = width;
  impl_->height = height;
  impl_->temp = temp_video_path(path);
  impl_->writer.open(impl_->temp, cv::VideoWriter::fourcc('m', 'p', '4', 'v'), fps,
                     cv::Size(width, height));
  if (!impl_->writer.isOpened()) {
    std::error_code ignored;
    std::filesystem::remove(impl_->temp, ignored);
    delete impl_;
    impl_ = nullptr;
    throw UserError("cannot open video '" + path + "' for writing (mp4v)");
  }
}

VideoWriter::~VideoWriter() {
  // Not closed: an error or a signal stopped the work, and a half video must not replace one.
  if (!impl_) return;
  impl_->writer.release();
  std::error_code ignored;
  std::filesystem::remove(impl_->temp, ignored);
  delete impl_;
}

void VideoWriter::write(const Image& frame) {
  EFFLOW_CHECK(impl_) << "video closed";
  EFFLOW_CHECK(frame.width == impl_->width && frame.height == impl_->height)
      << "frame size " << frame.width << "x" << frame.height;
  impl_->writer.write(to_bgr(frame));
}

void VideoWriter::close(const std::string& path) {
  path_ = path;
  close();
}

void VideoWriter::close() {
  if (!impl_) return;
  impl_->writer.release();
  const std::string temp = impl_->temp;
  delete impl_;
  impl_ = nullptr;
  std::error_code error;
  const bool written = std::filesystem::file_size(temp, error) > 0 && !error;
  if (written) std::filesystem::rename(temp, path_, error);
  if (!written || error) {
    std::error_code ignored;
    std::filesystem::remove(temp, ignored);
    throw UserError("video '" + path_ + "': cannot write" +
                    (error ? ": " + error.message() : std::string(" (disk full?)")));
  }
}

}  // namespace efflow::sim
