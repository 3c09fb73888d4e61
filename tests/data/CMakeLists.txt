efflow_add_test(data_sequence_dataset_test sequence_dataset_test.cc)
efflow_add_test(data_robomimic_compat_test robomimic_compat_test.cc)
# Writes odd files itself with the HDF5 C++ API (efflow::core keeps HDF5 private).
target_include_directories(data_robomimic_compat_test PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(data_robomimic_compat_test PRIVATE ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES})
