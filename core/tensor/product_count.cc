#include "efflow/tensor/product_count.h"

#include <atomic>

namespace efflow {
namespace {
std::atomic<int64_t> multiply_adds{0};
}  // namespace

int64_t executed_multiply_adds() { return multiply_adds.load(std::memory_order_relaxed); }

void detail::count_multiply_adds(int64_t n) {
  multiply_adds.fetch_add(n, std::memory_order_relaxed);
}

}  // namespace efflow
