efflow_add_task(lift lift_task.cc)
