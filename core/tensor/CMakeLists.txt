# core/tensor (engine layer): storage, kernels, reverse-mode autodiff, threads.
target_sources(efflow_engine PRIVATE
  tensor.cc block_pool.cc autograd.cc threads.cc product_count.cc
  ops_elementwise.cc ops_reduce.cc ops_shape.cc ops_linalg.cc
  ops_conv.cc ops_pool.cc ops_norm.cc ops_loss.cc ops_embedding.cc
  gradcheck.cc)
