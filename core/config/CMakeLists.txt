# core/config: YAML configs (yaml-cpp stays private: no public header includes it).
target_sources(efflow_core PRIVATE config.cc schema.cc)
target_link_libraries(efflow_core PRIVATE yaml-cpp)
# Last place `defaults:` entries are looked up, so configs outside the tree can build on the
# shipped ones (a missing folder is simply not found).
target_compile_definitions(efflow_core PRIVATE
  EFFLOW_SOURCE_CONFIG_DIR="${PROJECT_SOURCE_DIR}/configs")
