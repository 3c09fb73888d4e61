target_sources(efflow_core PRIVATE
  tensor.cc autograd.cc threads.cc child_process.cc atomic_file.cc
  ops_elementwise.cc ops_reduce.cc ops_shape.cc ops_linalg.cc
  gradcheck.cc)
foreach(optional ops_conv.cc ops_pool.cc ops_norm.cc ops_loss.cc ops_embedding.cc)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${optional})
    target_sources(efflow_core PRIVATE ${optional})
  endif()
endforeach()
