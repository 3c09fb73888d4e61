efflow_add_test(data_sequence_dataset_test sequence_dataset_test.cc)
efflow_add_test(data_robomimic_compat_test robomimic_compat_test.cc)
# Writes odd files itself with the HDF5 C++ API (efflow::data keeps HDF5 private).
target_include_directories(data_robomimic_compat_test PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(data_robomimic_compat_test PRIVATE ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES})
# Hostile files made with the HDF5 C++ API: broken links, wrong object kinds, NaN values, damaged
# checkpoints.
efflow_add_test(data_hostile_hdf5_test hostile_hdf5_test.cc)
target_include_directories(data_hostile_hdf5_test PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(data_hostile_hdf5_test PRIVATE ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES})
# collect, replay and render run as processes (tests/train/efflow_process.h) on hostile input.
efflow_add_test(data_cli_test data_cli_test.cc LABELS process slow)
target_include_directories(data_cli_test PRIVATE ${CMAKE_SOURCE_DIR} ${HDF5_INCLUDE_DIRS})
target_link_libraries(data_cli_test PRIVATE ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES})
add_dependencies(data_cli_test efflow lift)
