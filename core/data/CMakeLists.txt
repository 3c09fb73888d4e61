# core/data: robomimic-layout HDF5 datasets and the training windows cut from them.
target_sources(efflow_core PRIVATE robomimic.cc sequence_dataset.cc)
target_include_directories(efflow_core PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(efflow_core PRIVATE ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES})
