# core/config (config layer): YAML configs (yaml-cpp stays private: no public header includes it).
target_sources(efflow_config PRIVATE config.cc)
target_link_libraries(efflow_config PRIVATE yaml-cpp ${CMAKE_DL_LIBS})
# Last place `defaults:` entries are looked up, so configs outside the tree can build on the
# shipped ones: the source tree's configs/ from a build tree, the installed copy from an install.
# The install is found relative to libefflow_config (not by its configured prefix), so that
# `cmake --install build --prefix P` and a moved install tree work too.
file(RELATIVE_PATH config_dir_from_libdir ${CMAKE_INSTALL_FULL_LIBDIR}
     ${CMAKE_INSTALL_FULL_DATADIR}/efflow/configs)
target_compile_definitions(efflow_config PRIVATE
  EFFLOW_CORE_BUILD_LIB_DIR="$<TARGET_FILE_DIR:efflow_config>"
  EFFLOW_SOURCE_CONFIG_DIR="${PROJECT_SOURCE_DIR}/configs"
  EFFLOW_CONFIG_DIR_FROM_LIBDIR="${config_dir_from_libdir}"
  EFFLOW_INSTALL_CONFIG_DIR="${CMAKE_INSTALL_FULL_DATADIR}/efflow/configs")
