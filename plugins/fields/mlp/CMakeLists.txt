efflow_add_plugin(field_mlp mlp.cc)
