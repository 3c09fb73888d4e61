// Registration of the stack task plugin.
#include "efflow/registry/plugin_abi.h"
#include "stack_task.h"

EFFLOW_PLUGIN_LIBRARY("stack", "0.1.0",
                      efflow::plugin_entry<efflow::Task>(
                          "stack", "Bullet Panda stacks cube A on cube B; variants D0, D1",
                          {efflow::sim::expert_modes_param_spec()}, [](const efflow::Params& p) {
                            return new efflow::tasks::StackTask(
                                efflow::sim::expert_modes_from_params(p));
                          }));
