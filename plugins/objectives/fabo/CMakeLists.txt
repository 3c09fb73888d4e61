efflow_add_plugin(objective_fabo fabo.cc)
