# Benchmark programs. Each folder-less .cc here is one program; peer scripts (PyTorch) and the
# runners that compare against them sit beside them; measured figures go in results/.
find_package(benchmark REQUIRED)
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cc)
foreach(src ${bench_sources})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE efflow::core CLI11::CLI11 nlohmann_json::nlohmann_json
                                        benchmark::benchmark)
endforeach()
# runtime_bench drives a bundle through the C API, as a robot's program does.
target_link_libraries(runtime_bench PRIVATE efflow::runtime)
