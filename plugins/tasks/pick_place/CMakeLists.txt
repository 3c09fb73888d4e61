efflow_add_task(pick_place pick_place_task.cc)
