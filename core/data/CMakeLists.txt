# core/data: robomimic-layout HDF5 datasets.
target_sources(efflow_core PRIVATE collect.cc robomimic.cc)
target_include_directories(efflow_core PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(efflow_core PRIVATE ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES})
