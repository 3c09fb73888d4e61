efflow_add_test(train_test train_test.cc)
efflow_add_test(train_symmetry_check_test symmetry_check_test.cc)
target_link_libraries(train_test PRIVATE nlohmann_json::nlohmann_json)
add_dependencies(train_test objective_cfm objective_fabo sampler_euler task_toy_mixture
                 task_toy_rotated_mixture field_mlp field_unet1d encoder_state_mlp)
# The demonstration data source, on files the test collects with lift's expert; the task's
# code is linked in (as in tests/sim), since a plugin is otherwise only dlopen'ed.
efflow_add_test(train_data_source_test data_source_test.cc)
target_include_directories(train_data_source_test PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(train_data_source_test PRIVATE lift_code)
efflow_add_test(train_cli_test train_cli_test.cc LABELS process)
# Reads the frames of the videos `efflow eval --video` writes.
target_include_directories(train_cli_test PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(train_cli_test PRIVATE ${OpenCV_LIBS})
add_dependencies(train_cli_test efflow objective_fabo sampler_euler task_toy_mixture field_mlp
                 encoder_state_mlp lift push_t field_unet1d encoder_state_equi field_equi_unet1d)
target_link_libraries(train_data_source_test PRIVATE nlohmann_json::nlohmann_json)
add_dependencies(train_data_source_test lift field_unet1d encoder_state_mlp encoder_image_cnn
                 encoder_image_equi encoder_state_equi field_equi_unet1d objective_fabo
                 sampler_euler)
efflow_add_test(sweep_test sweep_test.cc LABELS process)
add_dependencies(sweep_test efflow objective_cfm objective_fabo objective_meanflow sampler_euler
                 sampler_meanflow task_toy_mixture field_mlp encoder_state_mlp lift
                 encoder_state_equi field_equi_unet1d)
efflow_add_test(report_test report_test.cc)
add_dependencies(report_test objective_fabo sampler_euler task_toy_mixture field_mlp
                 encoder_state_mlp)
# README's main job (scripts/main-job.sh) at a tiny scale, through the efflow binary.
efflow_add_test(main_job_test main_job_test.cc LABELS process slow)
target_link_libraries(main_job_test PRIVATE nlohmann_json::nlohmann_json)
add_dependencies(main_job_test efflow stack encoder_state_equi field_equi_unet1d objective_fabo
                 sampler_euler)
# The one-step diagnostics on fields with known answers.
efflow_add_test(train_diagnostics_test diagnostics_test.cc)
target_link_libraries(train_diagnostics_test PRIVATE nlohmann_json::nlohmann_json)
add_dependencies(train_diagnostics_test objective_cfm sampler_euler)
efflow_add_test(disk_full_test disk_full_test.cc LABELS process)
add_dependencies(disk_full_test efflow lift field_unet1d encoder_state_mlp objective_fabo
                 sampler_euler)
# report.html rendered by headless chromium (a separate program: a browser, not efflow).
efflow_add_test(report_browser_test report_browser_test.cc LABELS process)
target_link_libraries(report_browser_test PRIVATE ${OpenCV_LIBS})
