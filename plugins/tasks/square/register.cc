// Registration of the square task plugin.
#include "efflow/registry/plugin_abi.h"
#include "square_task.h"

EFFLOW_PLUGIN_LIBRARY("square", "0.1.0",
                      efflow::plugin_entry<efflow::Task>(
                          "square", "Bullet Panda puts a square nut on a peg; variants D0, D1, D2",
                          {},
                          [](const efflow::Params&) { return new efflow::tasks::SquareTask(); }));
