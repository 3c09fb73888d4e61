efflow_add_test(params_test params_test.cc)
efflow_add_test(registry_test registry_test.cc)
target_compile_definitions(registry_test PRIVATE
  EFFLOW_FIXTURE_PLUGIN_DIR="${CMAKE_BINARY_DIR}/tests/plugin_fixtures")
target_link_libraries(registry_test PRIVATE ${CMAKE_DL_LIBS})
add_dependencies(registry_test efflow_plugin_fixtures)

# Out-of-tree plugin against the installed efflow. It installs the whole build, so it needs
# everything built (as ctest after a full build has).
add_test(NAME out_of_tree_plugin
  COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR} -DSOURCE_DIR=${CMAKE_SOURCE_DIR}
          -DWORK_DIR=${CMAKE_BINARY_DIR}/tests/out_of_tree_work
          -P ${CMAKE_CURRENT_SOURCE_DIR}/out_of_tree_test.cmake)
set_tests_properties(out_of_tree_plugin PROPERTIES TIMEOUT 300)
efflow_label_test(out_of_tree_plugin LABELS process slow)
