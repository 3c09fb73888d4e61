efflow_add_plugin(sampler_euler euler.cc)
