# The runtime of trained policies: policy bundles and the decision loop (policy layer), and the
# C API (libefflow_runtime) that a robot's own loop links.
target_sources(efflow_policy PRIVATE decision_runtime.cc bundle.cc)
target_link_libraries(efflow_policy PRIVATE nlohmann_json::nlohmann_json)

# libefflow_runtime: the C API (c_api.h). It links the policy layer and what is below it, none
# of the simulator's, dataset's, config files' or plots' libraries (tests/layering checks this
# with ldd), and loads the bundle's plugins by name as efflow does.
add_library(efflow_runtime SHARED c_api.cc)
add_library(efflow::runtime ALIAS efflow_runtime)
set_target_properties(efflow_runtime PROPERTIES OUTPUT_NAME efflow_runtime EXPORT_NAME runtime)
target_include_directories(efflow_runtime PUBLIC
  $<BUILD_INTERFACE:${EFFLOW_GENERATED_INCLUDE}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(efflow_runtime PRIVATE efflow_policy)
file(RELATIVE_PATH EFFLOW_PC_TO_PREFIX ${CMAKE_INSTALL_FULL_LIBDIR}/pkgconfig ${CMAKE_INSTALL_PREFIX})
string(REGEX REPLACE "/$" "" EFFLOW_PC_TO_PREFIX "${EFFLOW_PC_TO_PREFIX}")
configure_file(efflow-runtime.pc.in ${CMAKE_BINARY_DIR}/efflow-runtime.pc @ONLY)
install(FILES ${CMAKE_BINARY_DIR}/efflow-runtime.pc
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
install(FILES efflow_runtime.py DESTINATION ${CMAKE_INSTALL_DATADIR}/efflow/python)
