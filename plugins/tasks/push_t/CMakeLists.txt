efflow_add_plugin(push_t register.cc push_t_task.cc push_t_expert.cc)
