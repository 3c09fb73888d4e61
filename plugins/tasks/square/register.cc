// Registration of the square task plugin.
#include "efflow/registry/plugin_abi.h"
#include "square_task.h"

EFFLOW_PLUGIN_LIBRARY("square", "0.1.0",
                      efflow::plugin_entry<efflow::Task>(
                          "square", "Bullet Panda puts a square nut on a peg; variants D0, D1, D2",
                          {efflow::sim::expert_modes_param_spec()}, [](const efflow::Params& p) {
                            return new efflow::tasks::SquareTask(
                                efflow::sim::expert_modes_from_params(p));
                          }));
