efflow_add_test(params_test params_test.cc)
efflow_add_test(registry_test registry_test.cc)
target_compile_definitions(registry_test PRIVATE
  EFFLOW_FIXTURE_PLUGIN_DIR="${CMAKE_BINARY_DIR}/tests/plugin_fixtures")
target_link_libraries(registry_test PRIVATE ${CMAKE_DL_LIBS})
add_dependencies(registry_test efflow_plugin_fixtures)
