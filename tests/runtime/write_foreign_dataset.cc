// Writes a robomimic-layout dataset of a task efflow does not simulate, for the data-only test
// (data_only.sh): observation keys no efflow task declares ("object", a 10-D not-equivariant
// vector; "eef_pos", "eef_quat", "gripper"), robomimic's 7-D actions (position, axis-angle,
// gripper), and env_args naming a foreign environment. Smooth, deterministic trajectories: a
// reach towards a per-demo target, the action a function of the state.
//   write_foreign_dataset OUT.hdf5 [DEMOS]
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <string>

#include "efflow/base/error.h"
#include "efflow/data/robomimic.h"

namespace {

efflow::ObservationArray array(std::vector<float> values) {
  efflow::ObservationArray a;
  a.shape = {static_cast<int64_t>(values.size())};
  a.f32 = std::move(values);
  return a;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || argc > 3) {
    std::cerr << "usage: write_foreign_dataset OUT.hdf5 [DEMOS]" << std::endl;
    return 2;
  }
  const int demos = argc == 3 ? std::atoi(argv[2]) : 12;
  try {
    efflow::data::RobomimicWriter writer(
        argv[1], R"({"env_name": "MyRobotReach", "type": 1, "env_kwargs": {}})");
    for (int d = 0; d < demos; ++d) {
      efflow::data::Demo demo;
      const double target[3] = {0.1 * std::cos(d), 0.1 * std::sin(d), 0.05 + 0.01 * (d % 3)};
      double pos[3] = {0.0, 0.0, 0.2};
      const int steps = 30 + d % 5;
      for (int t = 0; t < steps; ++t) {
        efflow::ObservationDict obs;
        obs["eef_pos"] = array({float(pos[0]), float(pos[1]), float(pos[2])});
        const double yaw = 0.3 * d + 0.02 * t;
        obs["eef_quat"] = array({0.f, 0.f, float(std::sin(yaw / 2)), float(std::cos(yaw / 2))});
        obs["gripper"] = array({float(0.04 - 0.001 * t), float(-0.04 + 0.001 * t)});
        std::vector<float> object(10);
        for (int k = 0; k < 10; ++k) object[k] = float(std::sin(0.1 * t + k + d));
        obs["object"] = array(object);
        std::vector<double> action = {pos[0] + 0.2 * (target[0] - pos[0]),
                                      pos[1] + 0.2 * (target[1] - pos[1]),
                                      pos[2] + 0.2 * (target[2] - pos[2]),
                                      0.0,
                                      0.0,
                                      yaw,
                                      t < steps / 2 ? -1.0 : 1.0};
        for (int k = 0; k < 3; ++k) pos[k] = action[k];
        demo.actions.push_back(action);
        demo.rewards.push_back(t == steps - 1 ? 1.0 : 0.0);
        demo.dones.push_back(t == steps - 1 ? 1 : 0);
        demo.states.push_back({pos[0], pos[1], pos[2]});
        demo.next_obs.push_back(obs);
        demo.obs.push_back(std::move(obs));
      }
      writer.add_demo(demo);
    }
    writer.finish(0.25);
  } catch (const efflow::UserError& e) {
    std::cerr << "write_foreign_dataset: " << e.what() << std::endl;
    return 2;
  }
  return 0;
}
