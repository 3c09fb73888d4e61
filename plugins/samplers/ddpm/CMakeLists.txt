efflow_add_plugin(sampler_ddpm ddpm.cc)
