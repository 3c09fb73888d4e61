efflow_add_plugin(pick_place register.cc pick_place_task.cc)
