efflow_add_task(push_t push_t_task.cc push_t_expert.cc)
