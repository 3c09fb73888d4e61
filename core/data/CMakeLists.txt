# core/data (data layer): robomimic-layout HDF5 datasets, the training windows cut from them, and
# checkpoint files. The one layer that links HDF5.
target_sources(efflow_data PRIVATE checkpoint_file.cc robomimic.cc sequence_dataset.cc)
target_include_directories(efflow_data PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(efflow_data PRIVATE ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES})
