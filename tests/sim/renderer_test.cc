// The rasteriser: the bird's-eye view of a rotated scene is the rotated image, and cameras see
// the scene (renderer_speed_test.cc: 84x84 frames are fast).
#include <gtest/gtest.h>

#include <set>

#include "plugins/tasks/stack/stack_task.h"

namespace efflow::sim {
namespace {

uint8_t pixel(const Image& im, int x, int y, int c) { return im.rgb[(y * im.width + x) * 3 + c]; }

TEST(Renderer, BirdviewOfARotatedSceneIsTheRotatedImage) {
  tasks::StackTask task;
  const int n = 84;
  task.reset(4, "D1", 0.0);
  const Image plain = task.render("birdview", n, n);
  task.reset(4, "D1", M_PI / 2);
  const Image turned = task.render("birdview", n, n);
  // A quarter turn about the centre maps pixel (x, y) to (y, n - 1 - x) here (image up is
  // world +x, right is world -y); only rasterisation ties on triangle edges may differ.
  int differ = 0, differ_unrotated = 0;
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      bool same = true, same_unrotated = true;
      for (int c = 0; c < 3; ++c) {
        same = same && pixel(plain, x, y, c) == pixel(turned, y, n - 1 - x, c);
        same_unrotated = same_unrotated && pixel(plain, x, y, c) == pixel(turned, x, y, c);
      }
      differ += !same;
      differ_unrotated += !same_unrotated;
    }
  EXPECT_LT(differ, n * n / 100);
  EXPECT_GT(differ_unrotated, differ + 40);
}

TEST(Renderer, CamerasSeeTheSceneAndUnknownCamerasAreErrors) {
  tasks::StackTask task;
  task.reset(0, "D0", 0.0);
  for (const std::string& camera : task.cameras()) {
    const Image im = task.render(camera, 84, 84);
    ASSERT_EQ(im.rgb.size(), 84u * 84u * 3u);
    // Not a blank frame: several distinct colours.
    std::set<int> colours;
    for (size_t p = 0; p < im.rgb.size(); p += 3)
      colours.insert(im.rgb[p] << 16 | im.rgb[p + 1] << 8 | im.rgb[p + 2]);
    EXPECT_GT(colours.size(), camera == "birdview" ? 2u : 5u) << camera;
  }
  EXPECT_THROW(task.render("sideview", 84, 84), UserError);
  const ObservationDict obs = task.observe(true);
  EXPECT_EQ(obs.at("agentview_image").shape, (Shape{84, 84, 3}));
  EXPECT_TRUE(obs.count("robot0_eye_in_hand_image"));
  EXPECT_TRUE(obs.count("birdview_image"));
}

}  // namespace
}  // namespace efflow::sim
