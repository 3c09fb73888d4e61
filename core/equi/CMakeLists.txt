# core/equi (engine layer): cyclic group C_N, representations, field types, equivariant layers, checks.
target_sources(efflow_engine PRIVATE
  action_layout.cc
  check.cc
  conv2d.cc
  equi_linear.cc
  field_type.cc
  fold.cc
  group.cc
  image_rotation.cc
  intertwiner.cc
  module.cc
  nonlinearity.cc
  normalization.cc
  pooling.cc
  resnet.cc
  selfcheck.cc
  unet1d.cc)
