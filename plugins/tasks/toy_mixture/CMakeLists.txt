efflow_add_plugin(task_toy_mixture toy_mixture.cc LAYER sim)
