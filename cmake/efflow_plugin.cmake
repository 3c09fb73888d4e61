# efflow_add_plugin(NAME SOURCES...): a plugin is a MODULE library linked against efflow::core
# only. In the efflow build tree it lands in build/plugins/; out of tree, wherever the caller's
# build puts it (point EFFLOW_PLUGIN_PATH there).
function(efflow_add_plugin name)
  add_library(${name} MODULE ${ARGN})
  target_link_libraries(${name} PRIVATE efflow::core)
  set_target_properties(${name} PROPERTIES PREFIX "" OUTPUT_NAME "efflow_plugin_${name}"
                                           CXX_VISIBILITY_PRESET hidden)
  if(DEFINED EFFLOW_BUILD_PLUGIN_DIR)
    set_target_properties(${name} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${EFFLOW_BUILD_PLUGIN_DIR})
    set_property(GLOBAL APPEND PROPERTY EFFLOW_BUILD_PLUGIN_FILES
                 efflow_plugin_${name}${CMAKE_SHARED_MODULE_SUFFIX})
    install(TARGETS ${name} LIBRARY DESTINATION ${EFFLOW_INSTALL_PLUGIN_DIR})
    add_dependencies(efflow_plugins ${name})
  endif()
endfunction()
