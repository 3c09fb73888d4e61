// image_equivariance_bench: how equivariant the paper's image trunk is on rendered scenes.
//
// For each scene (a task's reset seed) the scene is rendered as it is and turned about the
// vertical axis by each element g of C8 (Task::reset's scene rotation); each camera's 84x84
// frame is cut to its centre 76x76 patch (what a policy sees at evaluation) and fed to an
// EquiResNet (C8, weights from Rng(--weights-seed)). Per camera and g it prints
//   image_error   || I_g - R_g I || / || I ||           (inside the centred disk of the patch)
//   trunk_error   || f(I_g) - rho(g) f(I) || / || rho(g) f(I) ||
//   other_scene   the same with I_g of another scene (reset seed + 1000): the error of an
//                 unrelated image, the scale on which trunk_error is small or not
//   disk_error    trunk_error with both patches zero outside the centred disk: what is left
//                 when the patch's square border (which only quarter turns keep) is not seen
// with norms over all scenes together. The bird view (orthographic, objects only) turns with
// the scene, so for quarter turns the trunk error is that of rasterisation ties; the agent view
// (perspective, from the side, the robot in view) does not turn, whatever the network.
// One JSON line per (camera, g) and a markdown table.
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <vector>

#include "efflow/base/error.h"
#include "efflow/data/sequence_dataset.h"
#include "efflow/equi/image_rotation.h"
#include "efflow/equi/resnet.h"
#include "efflow/registry/registry.h"
#include "efflow/sim/task.h"
#include "efflow/tensor/autograd.h"
#include "efflow/tensor/ops.h"
#include "efflow/tensor/threads.h"

namespace {

using namespace efflow;

constexpr int kGroupOrder = 8;

// The centre size x size patch of each scene's frame of `camera`: [scenes, 3, size, size].
Tensor render_patches(Task& task, const std::string& variant, const std::vector<uint64_t>& seeds,
                      double angle_rad, const std::string& camera, int frame, int64_t size) {
  Tensor out = Tensor::empty({static_cast<int64_t>(seeds.size()), 3, size, size});
  float* dst = out.data<float>();
  for (size_t k = 0; k < seeds.size(); ++k) {
    task.reset(seeds[k], variant, angle_rad);
    const Image image = task.render(camera, frame, frame);
    const int64_t offset = (frame - size) / 2;
    data::image_patch_chw(image.rgb.data(), {frame, frame, 3}, offset, offset, size,
                          dst + k * 3 * size * size);
  }
  return out;
}

double norm(const Tensor& x) { return std::sqrt(sum(x * x).item()); }

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Equivariance of the C8 image trunk on rendered, turned scenes"};
  std::string task_name = "stack", variant = "D1";
  std::vector<std::string> cameras = {"birdview", "agentview"};
  int scenes = 8, frame = 84, threads = 1;
  int64_t size = 76, weights_seed = 0;
  uint64_t first_seed = 1;
  std::vector<int64_t> stage_fields = {2, 4, 8, 16};
  int64_t out_fields = 32;
  app.add_option("--task", task_name, "a task with cameras");
  app.add_option("--variant", variant);
  app.add_option("--cameras", cameras, "cameras to compare");
  app.add_option("--scenes", scenes, "reset seeds first-seed .. first-seed + scenes - 1")
      ->check(CLI::Range(1, 1000));
  app.add_option("--first-seed", first_seed);
  app.add_option("--frame", frame, "rendered frame side")->check(CLI::Range(32, 512));
  app.add_option("--size", size, "centre patch side (data.image_crop)")->check(CLI::Range(32, 512));
  app.add_option("--stage-fields", stage_fields, "EquiResNet regular fields per stage");
  app.add_option("--out-fields", out_fields, "EquiResNet output fields")
      ->check(CLI::Range(1, 65536));
  app.add_option("--weights-seed", weights_seed, "Rng seed of the trunk's weights");
  app.add_option("--threads", threads)->check(CLI::Range(1, 1024));
  CLI11_PARSE(app, argc, argv);
  if (size > frame) {
    std::cerr << "--size " << size << " does not fit the " << frame << " px frame\n";
    return 2;
  }
  set_num_threads(threads);
  NoGradGuard no_grad;

  std::shared_ptr<Task> task;
  try {
    task =
        Registry::global().create<Task>(task_name, std::map<std::string, ParamValue>{}, "--task");
  } catch (const UserError& e) {
    std::cerr << e.what() << "\n";
    return 2;
  }
  const equi::CyclicGroup group(kGroupOrder);
  Rng rng(static_cast<uint64_t>(weights_seed));
  equi::EquiResNetOptions options;
  options.stage_fields = stage_fields;
  options.out_fields = out_fields;
  const equi::EquiResNet trunk(group, size, options, rng);
  auto features = [&](const Tensor& images) {
    return trunk.forward(equi::GeometricTensor(images, trunk.in_type(), 1));
  };
  const Tensor disk = equi::circular_mask(size, size, size / 2.0);

  std::vector<uint64_t> seeds, other_seeds;
  for (int k = 0; k < scenes; ++k) {
    seeds.push_back(first_seed + k);
    other_seeds.push_back(first_seed + k + 1000);
  }
  std::printf(
      "| camera | rotation | image error (disk) | trunk error | another scene | trunk error, "
      "disk inputs |\n");
  std::printf("|---|---|---|---|---|---|\n");
  for (const std::string& camera : cameras) {
    const Tensor upright = render_patches(*task, variant, seeds, 0.0, camera, frame, size);
    const equi::GeometricTensor f = features(upright);
    const equi::GeometricTensor f_disk = features(upright * disk);
    for (int g = 1; g < kGroupOrder; ++g) {
      const double angle = 2 * M_PI * g / kGroupOrder;
      const Tensor turned = render_patches(*task, variant, seeds, angle, camera, frame, size);
      const Tensor other = render_patches(*task, variant, other_seeds, angle, camera, frame, size);
      const Tensor expected_image = equi::rotate_image_plane(upright, group, g);
      const double image_error = norm((turned - expected_image) * disk) / norm(upright * disk);
      const Tensor expected = f.transform_channels(g).tensor();
      const double trunk_error = norm(features(turned).tensor() - expected) / norm(expected);
      const double other_error = norm(features(other).tensor() - expected) / norm(expected);
      const Tensor expected_disk = f_disk.transform_channels(g).tensor();
      const double disk_error =
          norm(features(turned * disk).tensor() - expected_disk) / norm(expected_disk);
      const nlohmann::json j = {{"task", task_name},
                                {"variant", variant},
                                {"camera", camera},
                                {"g", g},
                                {"degrees", 360 * g / kGroupOrder},
                                {"scenes", scenes},
                                {"image_error", image_error},
                                {"trunk_error", trunk_error},
                                {"other_scene_error", other_error}};
      std::cerr << j.dump() << "\n";
      std::printf("| %s | %d deg | %.3g | %.3g | %.3g | %.3g |\n", camera.c_str(),
                  360 * g / kGroupOrder, image_error, trunk_error, other_error, disk_error);
    }
  }
  return 0;
}
