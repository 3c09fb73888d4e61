// Lift (robosuite): pick up a 4 cm cube and raise it more than 0.04 m above the table.
// D0: cube within +-0.05 m of the centre, random yaw; D1: within +-0.2 m.
#pragma once

#include "efflow/sim/staged_expert.h"
#include "efflow/sim/tabletop_task.h"

namespace efflow::tasks {

class LiftTask : public sim::TabletopTask {
 public:
  explicit LiftTask(sim::ExpertModes expert_modes = sim::ExpertModes::kBoth);
  bool success() const override;
  std::unique_ptr<Expert> make_expert(uint64_t seed) const override;

 protected:
  std::vector<sim::BodySpec> bodies() const override;
  std::vector<Eigen::Isometry3d> sample_poses(Rng& rng, const std::string& variant) const override;
};

}  // namespace efflow::tasks
