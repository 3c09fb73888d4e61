// Stack (robosuite / MimicGen): put the 4 cm cube A on the 5 cm cube B. Success: A is not
// grasped, more than 0.04 m above the table and touching B. D0: both cubes within +-0.08 m,
// random yaw; D1: within +-0.2 m.
#pragma once

#include "efflow/sim/staged_expert.h"
#include "efflow/sim/tabletop_task.h"

namespace efflow::tasks {

class StackTask : public sim::TabletopTask {
 public:
  explicit StackTask(sim::ExpertModes expert_modes = sim::ExpertModes::kBoth);
  bool success() const override;
  std::unique_ptr<Expert> make_expert(uint64_t seed) const override;

 protected:
  std::vector<sim::BodySpec> bodies() const override;
  std::vector<Eigen::Isometry3d> sample_poses(Rng& rng, const std::string& variant) const override;
};

}  // namespace efflow::tasks
