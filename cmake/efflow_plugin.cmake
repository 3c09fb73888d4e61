# efflow_add_plugin(NAME SOURCES... [LAYER layer]): a plugin is a MODULE library linked against
# efflow's core libraries only: by default all of them (efflow::core); LAYER policy links just
# base, engine and policy, which is all an encoder, field, objective or sampler needs, so that a
# deployed policy (libefflow_runtime) loads it without the simulator's or dataset's libraries;
# LAYER sim for a task. EFFLOW_PLUGIN_LAYER, when set, is the default LAYER. In the efflow build
# tree the plugin lands in build/plugins/; out of tree, wherever the caller's build puts it
# (point EFFLOW_PLUGIN_PATH there).
function(efflow_add_plugin name)
  cmake_parse_arguments(PARSE_ARGV 1 arg "" "LAYER" "")
  set(layer core)
  if(DEFINED EFFLOW_PLUGIN_LAYER)
    set(layer ${EFFLOW_PLUGIN_LAYER})
  endif()
  if(arg_LAYER)
    set(layer ${arg_LAYER})
  endif()
  add_library(${name} MODULE ${arg_UNPARSED_ARGUMENTS})
  target_link_libraries(${name} PRIVATE efflow::${layer})
  set_target_properties(${name} PROPERTIES PREFIX "" OUTPUT_NAME "efflow_plugin_${name}"
                                           CXX_VISIBILITY_PRESET hidden)
  if(DEFINED EFFLOW_BUILD_PLUGIN_DIR)
    set_target_properties(${name} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${EFFLOW_BUILD_PLUGIN_DIR})
    set_property(GLOBAL APPEND PROPERTY EFFLOW_BUILD_PLUGIN_FILES
                 efflow_plugin_${name}${CMAKE_SHARED_MODULE_SUFFIX})
    # Installed in <libdir>/efflow/plugins: the core libraries are two folders up.
    set_target_properties(${name} PROPERTIES INSTALL_RPATH "$ORIGIN/../..")
    install(TARGETS ${name} LIBRARY DESTINATION ${EFFLOW_INSTALL_PLUGIN_DIR})
    add_dependencies(efflow_plugins ${name})
  endif()
endfunction()
