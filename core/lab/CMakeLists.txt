# core/lab (lab layer): sweeps (local and Slurm), reports and their figures. The one layer that
# links PLplot: its C library with the cairo PNG driver (Debian libplplot-dev,
# plplot-driver-cairo).
target_sources(efflow_lab PRIVATE sweep.cc report.cc plot.cc)
target_link_libraries(efflow_lab PRIVATE nlohmann_json::nlohmann_json)
find_package(PkgConfig REQUIRED)
pkg_check_modules(PLPLOT REQUIRED IMPORTED_TARGET plplot)
target_link_libraries(efflow_lab PRIVATE PkgConfig::PLPLOT)
