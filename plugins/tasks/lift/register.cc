// Registration of the lift task plugin.
#include "efflow/registry/plugin_abi.h"
#include "lift_task.h"

EFFLOW_PLUGIN_LIBRARY("lift", "0.1.0",
                      efflow::plugin_entry<efflow::Task>(
                          "lift", "Bullet Panda lifts a cube (robosuite Lift); variants D0, D1", {},
                          [](const efflow::Params&) { return new efflow::tasks::LiftTask(); }));
