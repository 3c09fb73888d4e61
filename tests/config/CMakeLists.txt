efflow_add_test(config_test config_test.cc)
efflow_add_test(schema_test schema_test.cc)
target_compile_definitions(schema_test PRIVATE
  EFFLOW_FIXTURE_PLUGIN_DIR="${CMAKE_BINARY_DIR}/tests/plugin_fixtures")
add_dependencies(schema_test efflow_plugin_fixtures)
efflow_add_test(shipped_configs_test shipped_configs_test.cc)

# The commands themselves, through the efflow binary.
efflow_add_test(cli_test cli_test.cc LABELS process)
target_compile_definitions(cli_test PRIVATE
  EFFLOW_EXE="$<TARGET_FILE:efflow>"
  EFFLOW_FIXTURE_PLUGIN_DIR="${CMAKE_BINARY_DIR}/tests/plugin_fixtures")
# objective_fabo for `plugins describe`; the toy_cfm experiment's plugins for a one-step train.
add_dependencies(cli_test efflow efflow_plugin_fixtures objective_fabo task_toy_mixture
                 encoder_state_mlp field_mlp)
# Out-of-range numbers, several YAML documents, path-like names.
efflow_add_test(hostile_input_test hostile_input_test.cc)
# Huge maps in linear time: a speed bound.
efflow_add_test(config_many_keys_speed_test many_keys_speed_test.cc LABELS speed)
