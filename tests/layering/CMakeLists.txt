# The layers of core/ (core/CMakeLists.txt): includes of the source tree and the libraries the
# runtime and the policy-component plugins link (ldd).
efflow_add_test(layering_test layering_test.cc)
target_compile_definitions(layering_test PRIVATE
  EFFLOW_RUNTIME_LIBRARY="$<TARGET_FILE:efflow_runtime>"
  EFFLOW_SIM_LIBRARY="$<TARGET_FILE:efflow_sim>")
add_dependencies(layering_test efflow_runtime efflow_plugins)
