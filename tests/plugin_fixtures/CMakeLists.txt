# Tiny plugin libraries for the registry and config tests. Each lands in its own folder under
# the build tree's tests/plugin_fixtures/, never in plugins/, so the real search path never
# sees them: good/ (well-formed), duplicate/, abi_mismatch/, size_mismatch/,
# param_spec_size_mismatch/, no_entry/, unresolved/, and plugin code that fails: hostile/
# (factories that throw or return null), bogus_kind/, throwing_descriptor/.
function(efflow_add_fixture_plugin name folder)
  add_library(${name} MODULE ${ARGN})
  target_link_libraries(${name} PRIVATE efflow::core)
  set_target_properties(${name} PROPERTIES
    PREFIX "" OUTPUT_NAME "efflow_plugin_${name}"
    LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/${folder})
  add_dependencies(efflow_plugin_fixtures ${name})
endfunction()

add_custom_target(efflow_plugin_fixtures)
efflow_add_fixture_plugin(test_widgets good widgets.cc)
efflow_add_fixture_plugin(test_widgets_copy duplicate duplicate.cc)
efflow_add_fixture_plugin(bad_abi abi_mismatch bad_abi.cc)
efflow_add_fixture_plugin(bad_size size_mismatch bad_abi.cc)
target_compile_definitions(bad_size PRIVATE BAD_SIZE)
efflow_add_fixture_plugin(bad_param_spec_size param_spec_size_mismatch bad_abi.cc)
target_compile_definitions(bad_param_spec_size PRIVATE BAD_PARAM_SPEC_SIZE)
efflow_add_fixture_plugin(no_entry no_entry no_entry.cc)
efflow_add_fixture_plugin(unresolved unresolved unresolved.cc)
efflow_add_fixture_plugin(hostile_widgets hostile hostile.cc)
efflow_add_fixture_plugin(bogus_kind_widgets bogus_kind hostile.cc)
target_compile_definitions(bogus_kind_widgets PRIVATE BOGUS_KIND)
efflow_add_fixture_plugin(throwing_descriptor throwing_descriptor hostile.cc)
target_compile_definitions(throwing_descriptor PRIVATE THROWING_DESCRIPTOR)
