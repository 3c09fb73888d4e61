efflow_add_plugin(objective_cfm cfm.cc)
