// EquiResNet: a C_N-equivariant residual image encoder in ResNet-18's layout (a stem, stages of
// basic blocks with 3x3 convolutions, GroupNorm and ReLU, widths doubling), from trivial input
// channels (RGB) to a vector of regular fields: the paper's encoder of the rotating camera.
//
// Quarter turns are exact all the way through, which fixes two choices a plain ResNet makes
// differently:
//   - every convolution has stride 1; the resolution halves in between by max pooling over
//     blocks that a quarter turn maps onto blocks (2x2 blocks of an even size, 3x3 windows at
//     stride 2 of an odd size), and max pooling each channel commutes with the permutation a
//     rotation applies to regular fields;
//   - the head is an equivariant convolution whose kernel covers the whole remaining grid (odd,
//     no padding), so the output keeps where things are, as Diffusion Policy's spatial softmax
//     does, and is one regular vector.
// Other rotations of C_N (45 degrees for C8) are approximate: the filters and the pooling
// windows are sampled on a square grid (conv2d.h).
#pragma once

#include <memory>
#include <vector>

#include "efflow/equi/conv2d.h"
#include "efflow/equi/module.h"
#include "efflow/equi/normalization.h"

namespace efflow::equi {

struct EquiResNetOptions {
  int64_t input_channels = 3;                           // trivial fields (RGB)
  std::vector<int64_t> stage_fields = {8, 16, 32, 64};  // regular fields of each stage
  int64_t blocks_per_stage = 2;
  int64_t stem_kernel = 5;       // odd
  int64_t out_fields = 64;       // regular fields of the output
  int64_t fields_per_group = 2;  // GroupNorm groups = fields / fields_per_group
};

class EFFLOW_EXPORT EquiResNet : public EquiModule {
 public:
  // `image_size`: the square input's side, which fixes the pooling and the head's kernel.
  // UserError for options that do not fit (an empty stage list, fields not divisible by
  // fields_per_group, an input too small for the stages, an even stem kernel).
  EquiResNet(const CyclicGroup& group, int64_t image_size, const EquiResNetOptions& options,
             Rng& rng);
  std::string type_name() const override { return "EquiResNet"; }
  // x [B, input_channels, S, S] (trivial fields on axis 1) -> [B, out_fields * N] (channel last).
  GeometricTensor forward(const GeometricTensor& x) const override;
  int64_t image_size() const { return image_size_; }

  class BasicBlock;

 private:
  int64_t image_size_;
  int64_t head_pools_ = 0;  // halvings after the last stage that make the grid odd
  std::shared_ptr<EquiConv2d> stem_;
  std::shared_ptr<EquiGroupNorm> stem_norm_;
  std::vector<std::vector<std::shared_ptr<BasicBlock>>> stages_;
  std::shared_ptr<EquiConv2d> head_;
};

// Halves an S x S typed image exactly for quarter turns: 2x2 max pooling of an even S, 3x3
// windows at stride 2 (padding 1) of an odd S. -> [B, C, ceil(S/2), ceil(S/2)].
EFFLOW_EXPORT Tensor symmetric_max_pool(const Tensor& x);

}  // namespace efflow::equi
