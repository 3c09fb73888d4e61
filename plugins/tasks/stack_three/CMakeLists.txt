efflow_add_plugin(stack_three register.cc stack_three_task.cc)
