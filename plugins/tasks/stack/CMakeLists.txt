efflow_add_task(stack stack_task.cc)
