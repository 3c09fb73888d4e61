efflow_add_plugin(stack register.cc stack_task.cc)
