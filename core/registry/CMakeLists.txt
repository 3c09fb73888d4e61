# core/registry: plugin ABI, dlopen loader, (kind, name) index, typed parameters.
target_sources(efflow_core PRIVATE registry.cc)
# The loader tells the build tree from an install by where libefflow_core itself lives.
target_compile_definitions(efflow_core PRIVATE
  EFFLOW_CORE_BUILD_LIB_DIR="$<TARGET_FILE_DIR:efflow_core>"
  EFFLOW_VERSION_STRING="${PROJECT_VERSION}")
