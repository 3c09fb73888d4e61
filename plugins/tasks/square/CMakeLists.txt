efflow_add_task(square square_task.cc)
