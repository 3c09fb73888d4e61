efflow_add_test(config_test config_test.cc)
efflow_add_test(schema_test schema_test.cc)
target_compile_definitions(schema_test PRIVATE
  EFFLOW_FIXTURE_PLUGIN_DIR="${CMAKE_BINARY_DIR}/tests/plugin_fixtures")
add_dependencies(schema_test efflow_plugin_fixtures)
