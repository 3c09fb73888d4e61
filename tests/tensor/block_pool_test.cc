// The block pool under tensors, shapes and autograd nodes (core/tensor/block_pool.h): blocks
// come back to the thread that frees them, survive the thread that made them, and a repeated
// workload stops asking the system for memory.
#include "efflow/tensor/block_pool.h"

#include <gtest/gtest.h>

#include <cstring>
#include <semaphore>
#include <set>
#include <thread>
#include <vector>

#include "efflow/base/function_ref.h"
#include "efflow/tensor/ops.h"
#include "efflow/tensor/tensor.h"

namespace efflow {
namespace {

TEST(BlockPool, AFreedBlockIsTheNextOneOfItsSizeClass) {
  void* a = pool_allocate(40);
  pool_free(a, 40);
  void* b = pool_allocate(48);  // the same 16-byte class as 40
  EXPECT_EQ(a, b);
  void* c = pool_allocate(8);  // another class
  EXPECT_NE(c, b);
  pool_free(b, 48);
  pool_free(c, 8);
}

TEST(BlockPool, BlocksAreAlignedAndDistinctWhileLive) {
  std::vector<void*> live;
  std::set<void*> distinct;
  for (int i = 0; i < 1000; ++i) {
    const size_t bytes = 1 + static_cast<size_t>(i) % kMaxPooledBytes;
    void* p = pool_allocate(bytes);
    EXPECT_EQ(reinterpret_cast<uintptr_t>(p) % alignof(std::max_align_t), 0u);
    std::memset(p, 0xab, bytes);  // the whole block is the caller's
    live.push_back(p);
    distinct.insert(p);
  }
  EXPECT_EQ(distinct.size(), live.size());
  for (int i = 0; i < 1000; ++i) pool_free(live[i], 1 + static_cast<size_t>(i) % kMaxPooledBytes);
}

TEST(BlockPool, LargeRequestsGoToTheSystemAllocator) {
  void* p = pool_allocate(kMaxPooledBytes + 1);
  std::memset(p, 0, kMaxPooledBytes + 1);
  pool_free(p, kMaxPooledBytes + 1);
}

// Tensors made on worker threads that have ended are still valid, and freeing them on another
// thread is safe; the ended threads' free blocks are reused rather than lost.
TEST(BlockPool, TensorsOutliveTheThreadsThatMadeThem) {
  std::vector<Tensor> made(8);
  std::vector<std::thread> threads;
  for (int t = 0; t < 8; ++t) {
    threads.emplace_back([&made, t] {
      std::vector<Tensor> scratch;
      for (int i = 0; i < 100; ++i) scratch.push_back(Tensor::full({2, 3}, t));
      made[t] = add(scratch.front(), scratch.back());
    });
  }
  for (std::thread& thread : threads) thread.join();
  for (int t = 0; t < 8; ++t) {
    EXPECT_EQ(made[t].shape(), (Shape{2, 3}));
    EXPECT_EQ(made[t].to_vector(), std::vector<double>(6, 2.0 * t));
  }
  made.clear();  // freed on this thread
}

// Blocks made by one living thread and freed by another (a data-parallel shard's tensors, freed
// by the main thread) come back to the maker through the depot: the pool stops carving slabs.
// Before the per-thread lists were bounded, this carved 1000 / 64 new slabs every round.
TEST(BlockPool, BlocksFreedOnAnotherThreadAreReusedByTheirMaker) {
  constexpr int kRounds = 200, kBlocks = 1000;
  std::vector<void*> blocks(kBlocks);
  std::binary_semaphore made(0), freed(0);
  size_t slabs_after_warmup = 0;
  std::thread maker([&] {
    for (int round = 0; round < kRounds; ++round) {
      for (void*& b : blocks) b = pool_allocate(48);
      made.release();
      freed.acquire();
    }
  });
  for (int round = 0; round < kRounds; ++round) {
    made.acquire();
    for (void* b : blocks) pool_free(b, 48);
    if (round == 10) slabs_after_warmup = pool_slabs();
    freed.release();
  }
  maker.join();
  EXPECT_LE(pool_slabs() - slabs_after_warmup, 2u)
      << "the pool kept carving slabs for blocks that another thread freed";
}

TEST(FunctionRef, CallsTheReferencedCallableWithoutCopyingIt) {
  int calls = 0;
  auto count = [&calls](int by) { calls += by; };
  FunctionRef<void(int)> ref = count;
  ref(2);
  ref(3);
  EXPECT_EQ(calls, 5);
}

}  // namespace
}  // namespace efflow
