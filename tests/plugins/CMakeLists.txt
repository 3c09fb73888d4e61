efflow_add_test(plugins_fields_encoders_test fields_encoders_test.cc)
add_dependencies(plugins_fields_encoders_test field_mlp field_unet1d field_equi_unet1d encoder_state_mlp
                 encoder_state_equi encoder_image_cnn encoder_image_equi)
efflow_add_test(plugins_objectives_test objectives_test.cc)
add_dependencies(plugins_objectives_test objective_cfm objective_fabo objective_consistency_fm
                 objective_meanflow objective_ddpm sampler_euler sampler_ddpm sampler_ddim
                 sampler_meanflow)
add_dependencies(plugins_objectives_test field_mlp field_unet1d)
efflow_add_test(plugins_samplers_test samplers_test.cc)
add_dependencies(plugins_samplers_test sampler_euler sampler_ddpm sampler_ddim sampler_meanflow)
