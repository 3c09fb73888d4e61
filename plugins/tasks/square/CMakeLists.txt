efflow_add_plugin(square register.cc square_task.cc)
