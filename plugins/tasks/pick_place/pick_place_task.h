// Pick-and-place: a can and a box each go into their own bin, one after the other. Success:
// each object rests inside its bin (inside the walls, below their top) and is not grasped.
// D0: objects in a small region, bins fixed; D1: objects anywhere in the front half, bins move
// (objects start at least 7 cm off the bins, so that open fingers never land on a wall).
#pragma once

#include "efflow/sim/staged_expert.h"
#include "efflow/sim/tabletop_task.h"

namespace efflow::tasks {

class PickPlaceTask : public sim::TabletopTask {
 public:
  explicit PickPlaceTask(sim::ExpertModes expert_modes = sim::ExpertModes::kBoth);
  bool success() const override;
  std::unique_ptr<Expert> make_expert(uint64_t seed) const override;

 protected:
  std::vector<sim::BodySpec> bodies() const override;
  std::vector<Eigen::Isometry3d> sample_poses(Rng& rng, const std::string& variant) const override;
};

}  // namespace efflow::tasks
