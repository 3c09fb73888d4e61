// Registration of the pick_place task plugin.
#include "efflow/registry/plugin_abi.h"
#include "pick_place_task.h"

EFFLOW_PLUGIN_LIBRARY(
    "pick_place", "0.1.0",
    efflow::plugin_entry<efflow::Task>(
        "pick_place",
        "Bullet Panda puts a can and a box into two bins, in sequence; variants D0, D1",
        {efflow::sim::expert_modes_param_spec()}, [](const efflow::Params& p) {
          return new efflow::tasks::PickPlaceTask(efflow::sim::expert_modes_from_params(p));
        }));
