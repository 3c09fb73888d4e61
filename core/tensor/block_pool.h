// Small heap blocks reused per thread: the memory of tensor handles, shapes and the storage
// control blocks. A decision of a deployed policy creates hundreds of short-lived tensors; with
// the system allocator each of them costs three calls to malloc and free, and a robot's control
// loop wants none after its first call. Freed blocks go to the freeing thread's list for their
// size class and are handed out again from there: once a loop has run once, the same loop takes
// every block from the lists.
//
// Blocks up to kMaxPooledBytes come from slabs that are never returned to the system; larger
// requests go to operator new. A thread keeps a bounded number of free blocks and hands its
// surplus to a shared depot, which the other threads draw from before new slabs are carved, so
// the slabs' total stays bounded by the most blocks ever live at once plus those bounded lists,
// also when blocks are made on one thread and freed on another.
// Under AddressSanitizer a block on a free list is poisoned, so a use after free is still
// reported.
#pragma once

#include <cstddef>
#include <memory>
#include <vector>

#include "efflow_export.h"

namespace efflow {

inline constexpr size_t kMaxPooledBytes = 256;

// A block of at least `bytes` bytes, aligned to 16 (alignof(std::max_align_t)).
EFFLOW_EXPORT void* pool_allocate(size_t bytes);
// Gives back a block of pool_allocate(bytes), on any thread.
EFFLOW_EXPORT void pool_free(void* block, size_t bytes) noexcept;

// Slabs carved so far, all threads (a slab holds 64 blocks of one class): what the pool has
// taken from the system, for tests and diagnostics.
EFFLOW_EXPORT size_t pool_slabs();

// A standard allocator over the pool, for containers and std::allocate_shared.
template <class T>
struct PoolAllocator {
  using value_type = T;
  PoolAllocator() noexcept = default;
  template <class U>
  PoolAllocator(const PoolAllocator<U>&) noexcept {}
  T* allocate(size_t n) { return static_cast<T*>(pool_allocate(n * sizeof(T))); }
  void deallocate(T* p, size_t n) noexcept { pool_free(p, n * sizeof(T)); }
  template <class U>
  bool operator==(const PoolAllocator<U>&) const noexcept {
    return true;
  }
};

}  // namespace efflow
