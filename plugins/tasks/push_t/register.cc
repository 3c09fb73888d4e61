// Registration of the push_t task plugin.
#include "efflow/registry/plugin_abi.h"
#include "push_t_task.h"

EFFLOW_PLUGIN_LIBRARY("push_t", "0.1.0",
                      efflow::plugin_entry<efflow::Task>(
                          "push_t",
                          "Bullet Panda pushes a T block onto a T-shaped goal with a round "
                          "pusher; variants D0 (fixed goal), D1 (random goal)",
                          {},
                          [](const efflow::Params&) { return new efflow::tasks::PushTTask(); }));
