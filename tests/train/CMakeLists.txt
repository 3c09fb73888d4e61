efflow_add_test(train_test train_test.cc)
target_link_libraries(train_test PRIVATE nlohmann_json::nlohmann_json)
add_dependencies(train_test objective_cfm objective_fabo sampler_euler task_toy_mixture
                 task_toy_rotated_mixture field_mlp field_unet1d encoder_state_mlp)
