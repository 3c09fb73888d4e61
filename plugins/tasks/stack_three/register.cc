// Registration of the stack_three task plugin.
#include "efflow/registry/plugin_abi.h"
#include "stack_three_task.h"

EFFLOW_PLUGIN_LIBRARY("stack_three", "0.1.0",
                      efflow::plugin_entry<efflow::Task>(
                          "stack_three",
                          "Bullet Panda stacks three cubes (C on A on B); variants D0, D1",
                          {efflow::sim::expert_modes_param_spec()}, [](const efflow::Params& p) {
                            return new efflow::tasks::StackThreeTask(
                                efflow::sim::expert_modes_from_params(p));
                          }));
