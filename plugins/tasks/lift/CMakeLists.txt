efflow_add_plugin(lift register.cc lift_task.cc)
