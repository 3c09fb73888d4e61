efflow_add_plugin(field_unet1d unet1d.cc)
