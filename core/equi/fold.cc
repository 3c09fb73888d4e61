#include "efflow/equi/fold.h"

#include "efflow/tensor/ops.h"

namespace efflow::equi {

Tensor fold_group_into_batch(const GeometricTensor& x) {
  const Tensor& t = x.tensor();
  if (!x.type().all_regular() || x.channel_axis() != t.dim() - 1 || t.dim() < 2) {
    throw UserError(
        "fold_group_into_batch: needs regular fields on the last axis of a tensor "
        "with a batch axis, got " +
        x.type().name() + " on axis " + std::to_string(x.channel_axis()) + " of " +
        shape_string(t.shape()));
  }
  const int64_t n = x.type().group().order();
  const int64_t c = x.type().num_fields();
  const int64_t b = t.size(0);
  const int64_t d = t.dim();
  // [B, M..., C*N] -> [B, M..., C, N] -> [B, N, M..., C] -> [B*N, M..., C]
  Shape split = t.shape();
  split.back() = c;
  split.push_back(n);
  Shape order = {0, d};
  for (int64_t a = 1; a < d; ++a) order.push_back(a);
  Tensor moved = permute(reshape(t, split), order);
  Shape folded = moved.shape();
  folded.erase(folded.begin());
  folded[0] = b * n;
  return reshape(moved, folded);
}

GeometricTensor unfold_group_from_batch(const Tensor& folded, const CyclicGroup& group) {
  const int64_t n = group.order();
  if (folded.dim() < 2 || folded.size(0) % n != 0) {
    throw UserError("unfold_group_from_batch: leading axis of " + shape_string(folded.shape()) +
                    " is not a multiple of the group order " + std::to_string(n));
  }
  const int64_t d = folded.dim();
  const int64_t c = folded.size(-1);
  // [B*N, M..., C] -> [B, N, M..., C] -> [B, M..., C, N] -> [B, M..., C*N]
  Shape split = folded.shape();
  split[0] = folded.size(0) / n;
  split.insert(split.begin() + 1, n);
  Shape order = {0};
  for (int64_t a = 2; a <= d; ++a) order.push_back(a);
  order.push_back(1);
  Tensor moved = permute(reshape(folded, split), order);
  Shape merged = moved.shape();
  merged.pop_back();
  merged.back() = c * n;
  return GeometricTensor(reshape(moved, merged), FieldType::regular(group, c), -1);
}

Tensor repeat_for_group(const Tensor& x, const CyclicGroup& group) {
  const int64_t n = group.order();
  if (x.dim() < 1) throw UserError("repeat_for_group: needs a batch axis");
  Shape expanded = x.shape();
  expanded.insert(expanded.begin() + 1, n);
  Tensor e = expand(unsqueeze(x, 1), expanded);
  Shape merged = x.shape();
  merged[0] *= n;
  return reshape(e, merged);
}

}  // namespace efflow::equi
