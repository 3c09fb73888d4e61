# core/registry (policy layer): plugin ABI, dlopen loader, (kind, name) index, plugin blocks
# and config schemas (schema.h).
target_sources(efflow_policy PRIVATE registry.cc schema.cc)
target_link_libraries(efflow_policy PRIVATE ${CMAKE_DL_LIBS})
# The loader tells the build tree from an install by where the core libraries live (every
# layer is written to the same folder), and finds the plugins beside them.
target_compile_definitions(efflow_policy PRIVATE
  EFFLOW_CORE_BUILD_LIB_DIR="$<TARGET_FILE_DIR:efflow_policy>"
  EFFLOW_BUILD_PLUGIN_DIR="${EFFLOW_BUILD_PLUGIN_DIR}"
  EFFLOW_INSTALL_PLUGIN_DIR="${CMAKE_INSTALL_PREFIX}/${EFFLOW_INSTALL_PLUGIN_DIR}")
