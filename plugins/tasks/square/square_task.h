// Square (robosuite / MimicGen nut assembly): a square nut (outer 0.0875 m, hole 0.0455 m,
// 0.02 m thick, with a handle) goes over a 0.032 x 0.032 x 0.2 m peg. Success: the nut within
// 0.03 m of the peg in x and y, below table + 0.05 m, released. D0: nut in a small region with
// random yaw, peg fixed; D1: nut anywhere, peg moves; D2: both anywhere, peg yaw random.
#pragma once

#include "efflow/sim/staged_expert.h"
#include "efflow/sim/tabletop_task.h"

namespace efflow::tasks {

class SquareTask : public sim::TabletopTask {
 public:
  explicit SquareTask(sim::ExpertModes expert_modes = sim::ExpertModes::kBoth);
  bool success() const override;
  std::unique_ptr<Expert> make_expert(uint64_t seed) const override;

 protected:
  std::vector<sim::BodySpec> bodies() const override;
  std::vector<Eigen::Isometry3d> sample_poses(Rng& rng, const std::string& variant) const override;
};

}  // namespace efflow::tasks
