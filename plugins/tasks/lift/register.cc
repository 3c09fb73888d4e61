// Registration of the lift task plugin.
#include "efflow/registry/plugin_abi.h"
#include "lift_task.h"

EFFLOW_PLUGIN_LIBRARY("lift", "0.1.0",
                      efflow::plugin_entry<efflow::Task>(
                          "lift", "Bullet Panda lifts a cube (robosuite Lift); variants D0, D1",
                          {efflow::sim::expert_modes_param_spec()}, [](const efflow::Params& p) {
                            return new efflow::tasks::LiftTask(
                                efflow::sim::expert_modes_from_params(p));
                          }));
