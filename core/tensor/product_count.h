// Multiply-adds of the matrix products the engine has executed in this process: every product
// (linear layers, convolutions through their GEMMs, batched products, weight expansions) adds
// its m x k x n once, so the FLOPs of a piece of work are 2 x the difference across it. For
// rooflines (benchmarks/policy_bench --cost): the count is of what ran, not of a model of the
// network. One relaxed atomic add per product.
#pragma once

#include <cstdint>

#include "efflow_export.h"

namespace efflow {

EFFLOW_EXPORT int64_t executed_multiply_adds();

namespace detail {
EFFLOW_EXPORT void count_multiply_adds(int64_t multiply_adds);
}  // namespace detail

}  // namespace efflow
