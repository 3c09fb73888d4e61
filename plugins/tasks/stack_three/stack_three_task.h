// Stack Three (MimicGen): cube A (4 cm) on cube B (5 cm), then cube C (4 cm) on A. Success: A
// touches B, C touches A, neither is grasped, C more than 0.08 m above the table.
// D0: cubes within +-0.10 m; D1: within +-0.20 m; random yaw.
#pragma once

#include "efflow/sim/staged_expert.h"
#include "efflow/sim/tabletop_task.h"

namespace efflow::tasks {

class StackThreeTask : public sim::TabletopTask {
 public:
  explicit StackThreeTask(sim::ExpertModes expert_modes = sim::ExpertModes::kBoth);
  bool success() const override;
  std::unique_ptr<Expert> make_expert(uint64_t seed) const override;

 protected:
  std::vector<sim::BodySpec> bodies() const override;
  std::vector<Eigen::Isometry3d> sample_poses(Rng& rng, const std::string& variant) const override;
};

}  // namespace efflow::tasks
