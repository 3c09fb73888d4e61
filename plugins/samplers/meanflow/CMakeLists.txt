efflow_add_plugin(sampler_meanflow meanflow.cc)
