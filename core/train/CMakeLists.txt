target_sources(efflow_core PRIVATE experiment.cc progress.cc trainer.cc evaluate.cc data_source.cc
               rollout.cc collect.cc sweep.cc report.cc plot.cc
               data_parallel.cc diagnostics.cc)
target_link_libraries(efflow_core PRIVATE nlohmann_json::nlohmann_json)
# Report figures: PLplot's C library with its cairo PNG driver (Debian libplplot-dev,
# plplot-driver-cairo).
find_package(PkgConfig REQUIRED)
pkg_check_modules(PLPLOT REQUIRED IMPORTED_TARGET plplot)
target_link_libraries(efflow_core PRIVATE PkgConfig::PLPLOT)
