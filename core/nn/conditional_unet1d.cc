#include "efflow/nn/conditional_unet1d.h"

#include "efflow/nn/embedding.h"
#include "efflow/tensor/ops.h"

namespace efflow::nn {
namespace {
constexpr SequenceLayout kLayout = SequenceLayout::kBatchInnermost;  // of every activation here
}  // namespace

Conv1dBlock::Conv1dBlock(int64_t in_channels, int64_t out_channels, int64_t kernel_size,
                         int64_t n_groups, Rng& rng) {
  auto block = register_module("block", std::make_shared<Sequential>());
  conv_ = block->push_back(
      std::make_shared<Conv1d>(in_channels, out_channels, kernel_size, rng,
                               Conv1dOptions{.padding = kernel_size / 2, .layout = kLayout}));
  norm_ = block->push_back(
      std::make_shared<GroupNorm>(n_groups, out_channels, 1e-5, /*affine=*/true, kLayout));
  block->push_back(std::make_shared<Mish>());
}

Tensor Conv1dBlock::forward(const Tensor& x) const {
  return mish(norm_->forward(conv_->forward(x)));
}

ConditionalResidualBlock1D::ConditionalResidualBlock1D(int64_t in_channels, int64_t out_channels,
                                                       int64_t cond_dim, int64_t kernel_size,
                                                       int64_t n_groups, bool cond_predict_scale,
                                                       Rng& rng)
    : out_channels_(out_channels), cond_predict_scale_(cond_predict_scale) {
  auto blocks = register_module("blocks", std::make_shared<ModuleList>());
  block0_ = blocks->push_back(
      std::make_shared<Conv1dBlock>(in_channels, out_channels, kernel_size, n_groups, rng));
  block1_ = blocks->push_back(
      std::make_shared<Conv1dBlock>(out_channels, out_channels, kernel_size, n_groups, rng));
  auto cond_encoder = register_module("cond_encoder", std::make_shared<Sequential>());
  cond_encoder->push_back(std::make_shared<Mish>());
  cond_linear_ = cond_encoder->push_back(std::make_shared<Linear>(
      cond_dim, cond_predict_scale ? 2 * out_channels : out_channels, rng));
  if (in_channels != out_channels)
    residual_conv_ = register_module("residual_conv",
                                     std::make_shared<Conv1d>(in_channels, out_channels, 1, rng,
                                                              Conv1dOptions{.layout = kLayout}));
}

Tensor ConditionalResidualBlock1D::forward(const Tensor& x, const Tensor& mish_cond) const {
  Tensor out = block0_->forward(x);
  const int64_t batch = x.size(2);
  Tensor embed = cond_linear_->forward(mish_cond);  // [B, 2C] or [B, C]
  if (cond_predict_scale_) {
    // Diffusion Policy: reshape to [B, 2, C, 1]; index 0 is the scale, 1 the bias.
    out = film(out, embed, kLayout);
  } else {
    out = out + reshape(transpose(embed, 0, 1), {out_channels_, 1, batch});
  }
  out = block1_->forward(out);
  return out + (residual_conv_ ? residual_conv_->forward(x) : x);
}

Downsample1d::Downsample1d(int64_t dim, Rng& rng) {
  conv_ = register_module(
      "conv", std::make_shared<Conv1d>(
                  dim, dim, 3, rng, Conv1dOptions{.stride = 2, .padding = 1, .layout = kLayout}));
}

Upsample1d::Upsample1d(int64_t dim, Rng& rng) {
  conv_ = register_module(
      "conv",
      std::make_shared<ConvTranspose1d>(
          dim, dim, 4, rng, ConvTranspose1dOptions{.stride = 2, .padding = 1, .layout = kLayout}));
}

namespace {
void validate(const ConditionalUnet1DOptions& o) {
  auto fail = [](const std::string& what) { throw UserError("ConditionalUnet1D: " + what); };
  if (o.input_dim <= 0) fail("input_dim must be positive, got " + std::to_string(o.input_dim));
  if (o.global_cond_dim < 0)
    fail("global_cond_dim must be >= 0, got " + std::to_string(o.global_cond_dim));
  if (o.diffusion_step_embed_dim < 4 || o.diffusion_step_embed_dim % 2 != 0)
    fail("diffusion_step_embed_dim must be even and >= 4, got " +
         std::to_string(o.diffusion_step_embed_dim));
  if (o.down_dims.empty()) fail("down_dims must not be empty");
  if (o.kernel_size <= 0 || o.kernel_size % 2 == 0)
    fail("kernel_size must be odd and positive, got " + std::to_string(o.kernel_size));
  for (int64_t d : o.down_dims)
    if (o.n_groups <= 0 || d <= 0 || d % o.n_groups != 0)
      fail("each of down_dims must be a positive multiple of n_groups = " +
           std::to_string(o.n_groups) + ", got " + std::to_string(d));
  // The final Conv1dBlock uses GroupNorm(8) whatever n_groups is, as Diffusion Policy's does.
  if (o.down_dims[0] % 8 != 0)
    fail("down_dims[0] must be a multiple of 8 (final block's GroupNorm), got " +
         std::to_string(o.down_dims[0]));
}
}  // namespace

ConditionalUnet1D::ConditionalUnet1D(const ConditionalUnet1DOptions& options, Rng& rng)
    : options_(options) {
  validate(options);
  const auto& o = options_;
  std::vector<int64_t> all_dims = {o.input_dim};
  all_dims.insert(all_dims.end(), o.down_dims.begin(), o.down_dims.end());
  const int64_t dsed = o.diffusion_step_embed_dim;
  const int64_t cond_dim = dsed + o.global_cond_dim;
  const int64_t levels = static_cast<int64_t>(o.down_dims.size());
  auto block = [&](int64_t in, int64_t out) {
    return std::make_shared<ConditionalResidualBlock1D>(in, out, cond_dim, o.kernel_size,
                                                        o.n_groups, o.cond_predict_scale, rng);
  };

  // Registration (and so parameter) order follows the PyTorch class's attribute order; the
  // random draws follow its construction order (mid, down, up, final, time embedding).
  auto mid_modules = register_module("mid_modules", std::make_shared<ModuleList>());
  for (int i = 0; i < 2; ++i)
    mid_.push_back(mid_modules->push_back(block(all_dims.back(), all_dims.back())));

  auto down_modules = std::make_shared<ModuleList>();
  for (int64_t i = 0; i < levels; ++i) {
    const int64_t dim_in = all_dims[i], dim_out = all_dims[i + 1];
    auto level = std::make_shared<ModuleList>();
    Level l;
    l.res1 = level->push_back(block(dim_in, dim_out));
    l.res2 = level->push_back(block(dim_out, dim_out));
    if (i < levels - 1)
      l.resample = level->push_back(std::make_shared<Downsample1d>(dim_out, rng));
    else
      l.resample = level->push_back(std::make_shared<Identity>());
    down_modules->push_back(level);
    down_.push_back(l);
  }
  // Up levels pair with the down levels in reverse, all but the first; every one upsamples
  // (Diffusion Policy's is_last test never fires there).
  auto up_modules = std::make_shared<ModuleList>();
  for (int64_t i = levels - 1; i >= 1; --i) {
    const int64_t dim_in = all_dims[i], dim_out = all_dims[i + 1];
    auto level = std::make_shared<ModuleList>();
    Level l;
    l.res1 = level->push_back(block(dim_out * 2, dim_in));
    l.res2 = level->push_back(block(dim_in, dim_in));
    l.resample = level->push_back(std::make_shared<Upsample1d>(dim_in, rng));
    up_modules->push_back(level);
    up_.push_back(l);
  }
  auto final_conv = std::make_shared<Sequential>();
  final_conv->push_back(
      std::make_shared<Conv1dBlock>(o.down_dims[0], o.down_dims[0], o.kernel_size, 8, rng));
  final_conv->push_back(std::make_shared<Conv1d>(o.down_dims[0], o.input_dim, 1, rng,
                                                 Conv1dOptions{.layout = kLayout}));

  diffusion_step_encoder_ =
      register_module("diffusion_step_encoder", time_embedding_mlp(dsed, rng));
  register_module("up_modules", up_modules);
  register_module("down_modules", down_modules);
  final_conv_ = register_module("final_conv", final_conv);
}

Tensor ConditionalUnet1D::time_embedding(const Tensor& timestep) const {
  Tensor t = timestep;
  if (t.dim() == 0) t = reshape(t, {1});
  EFFLOW_CHECK(t.dim() == 1) << "ConditionalUnet1D: timestep must be [B] or one value, got "
                             << shape_string(t.shape());
  return diffusion_step_encoder_->forward(t);
}

Tensor ConditionalUnet1D::forward(const Tensor& sample, const Tensor& timestep,
                                  const Tensor& global_cond) const {
  return forward_with_time_embedding(sample, time_embedding(timestep), global_cond);
}

Tensor ConditionalUnet1D::forward_with_time_embedding(const Tensor& sample,
                                                      const Tensor& time_embedding,
                                                      const Tensor& global_cond) const {
  EFFLOW_CHECK(sample.dim() == 3 && sample.size(2) == options_.input_dim)
      << "ConditionalUnet1D: sample must be [B, T, " << options_.input_dim << "], got "
      << shape_string(sample.shape());
  const int64_t batch = sample.size(0);
  const int64_t factor = int64_t{1} << (down_.size() - 1);
  EFFLOW_CHECK(sample.size(1) % factor == 0)
      << "ConditionalUnet1D: horizon " << sample.size(1) << " must be divisible by " << factor;
  const int64_t embed_dim = options_.diffusion_step_embed_dim;
  EFFLOW_CHECK(time_embedding.dim() == 2 && time_embedding.size(1) == embed_dim &&
               (time_embedding.size(0) == batch || time_embedding.size(0) == 1))
      << "ConditionalUnet1D: timestep must be [B] or one value (time embedding [" << batch
      << " or 1, " << embed_dim << "]), got embedding " << shape_string(time_embedding.shape());
  Tensor cond =
      time_embedding.size(0) == batch ? time_embedding : expand(time_embedding, {batch, embed_dim});
  if (options_.global_cond_dim > 0) {
    EFFLOW_CHECK(global_cond.defined() && global_cond.dim() == 2 && global_cond.size(0) == batch &&
                 global_cond.size(1) == options_.global_cond_dim)
        << "ConditionalUnet1D: global_cond must be [" << batch << ", " << options_.global_cond_dim
        << "], got " << (global_cond.defined() ? shape_string(global_cond.shape()) : "undefined");
    cond = concat({cond, global_cond}, 1);
  } else {
    EFFLOW_CHECK(!global_cond.defined()) << "ConditionalUnet1D: built without global condition";
  }

  const Tensor mish_cond = mish(cond);    // the first layer of every block's cond encoder
  Tensor x = permute(sample, {2, 1, 0});  // [B, T, Da] -> [Da, T, B]
  std::vector<Tensor, PoolAllocator<Tensor>> skips;  // no malloc per forward pass
  skips.reserve(down_.size());
  for (const Level& level : down_) {
    x = level.res1->forward(x, mish_cond);
    x = level.res2->forward(x, mish_cond);
    skips.push_back(x);
    x = level.resample->forward(x);
  }
  for (const auto& block : mid_) x = block->forward(x, mish_cond);
  for (const Level& level : up_) {
    x = concat({x, skips.back()}, 0);
    skips.pop_back();
    x = level.res1->forward(x, mish_cond);
    x = level.res2->forward(x, mish_cond);
    x = level.resample->forward(x);
  }
  x = final_conv_->forward(x);
  return permute(x, {2, 1, 0});
}

}  // namespace efflow::nn
