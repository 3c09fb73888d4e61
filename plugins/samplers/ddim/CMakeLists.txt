efflow_add_plugin(sampler_ddim ddim.cc)
