efflow_add_plugin(objective_ddpm ddpm.cc)
