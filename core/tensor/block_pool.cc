#include "efflow/tensor/block_pool.h"

#include <array>
#include <atomic>
#include <mutex>
#include <new>

#if defined(__has_feature)
#if __has_feature(address_sanitizer)
#define EFFLOW_ASAN 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__)
#define EFFLOW_ASAN 1
#endif
#ifdef EFFLOW_ASAN
#include <sanitizer/asan_interface.h>
#define EFFLOW_POISON(p, n) ASAN_POISON_MEMORY_REGION(p, n)
#define EFFLOW_UNPOISON(p, n) ASAN_UNPOISON_MEMORY_REGION(p, n)
#else
#define EFFLOW_POISON(p, n) ((void)(p), (void)(n))
#define EFFLOW_UNPOISON(p, n) ((void)(p), (void)(n))
#endif

namespace efflow {
namespace {

constexpr size_t kGranule = 16;
constexpr size_t kClasses = kMaxPooledBytes / kGranule;
constexpr size_t kBlocksPerSlab = 64;
// A thread keeps at most this many free blocks of a class. Past it, half go to the depot, where
// the threads that allocate take them from: blocks made on one thread and freed on another (a
// data-parallel shard's gradients, freed by the main thread) would otherwise pile up on the
// freeing thread's list while the making thread carves new slabs at every step.
constexpr size_t kMaxFreePerThread = 512;
constexpr size_t kMovedAtOnce = kMaxFreePerThread / 2;

size_t class_of(size_t bytes) { return bytes == 0 ? 0 : (bytes - 1) / kGranule; }
size_t class_bytes(size_t c) { return (c + 1) * kGranule; }

// A free block holds the next free block of its list.
struct FreeBlock {
  FreeBlock* next;
};

// A chain of free blocks, head to tail.
struct FreeChain {
  FreeBlock* head = nullptr;
  FreeBlock* tail = nullptr;
  size_t count = 0;
};

std::atomic<size_t> g_slabs{0};

// What outlives the threads: the slabs (so that leak checkers see them referenced) and the free
// blocks that threads have handed back (ended threads' lists, and the surplus of threads that
// free more than they allocate). Threads take these before new slabs are carved.
class Depot {
 public:
  static Depot& instance() {
    static Depot* depot = new Depot();  // never destroyed: blocks are freed during exit
    return *depot;
  }
  // Up to kMovedAtOnce free blocks of class c: handed-back ones, else a new slab's.
  FreeChain refill(size_t c) {
    std::lock_guard<std::mutex> lock(mutex_);
    FreeChain chain;
    if (FreeBlock* list = free_[c]) {
      chain.head = list;
      FreeBlock* last = list;
      chain.count = 1;
      while (chain.count < kMovedAtOnce && last->next) {
        last = last->next;
        ++chain.count;
      }
      free_[c] = last->next;
      last->next = nullptr;
      chain.tail = last;
      return chain;
    }
    const size_t size = class_bytes(c);
    char* slab = static_cast<char*>(::operator new(size* kBlocksPerSlab));
    slabs_.push_back(slab);
    g_slabs.fetch_add(1, std::memory_order_relaxed);
    for (size_t i = kBlocksPerSlab; i-- > 0;) {
      auto* block = reinterpret_cast<FreeBlock*>(slab + i * size);
      block->next = chain.head;
      chain.head = block;
      if (!chain.tail) chain.tail = block;
    }
    chain.count = kBlocksPerSlab;
    return chain;
  }
  // One block of class c, for a thread that has ended.
  void* take_one(size_t c) {
    FreeChain chain = refill(c);
    FreeBlock* block = chain.head;
    chain.head = block->next;
    --chain.count;
    adopt(c, chain);
    return block;
  }
  // Takes the chain's blocks (unpoisoned: the depot reads their links).
  void adopt(size_t c, FreeChain chain) {
    if (chain.count == 0) return;
    std::lock_guard<std::mutex> lock(mutex_);
    chain.tail->next = free_[c];
    free_[c] = chain.head;
  }

 private:
  std::mutex mutex_;
  std::vector<char*> slabs_;
  std::array<FreeBlock*, kClasses> free_{};
};

// This thread's free lists and their lengths: trivially destructible, so that they can still be
// read while the thread's (and at exit, the program's) other objects are destroyed.
thread_local std::array<FreeBlock*, kClasses> t_free{};
thread_local std::array<size_t, kClasses> t_count{};
thread_local bool t_exited = false;

// The first n blocks of this thread's list of class c, unpoisoned, cut off the list.
FreeChain detach(size_t c, size_t n) {
  FreeChain chain;
  chain.head = t_free[c];
  FreeBlock* last = nullptr;
  for (FreeBlock* b = t_free[c]; b && chain.count < n; b = b->next) {
    EFFLOW_UNPOISON(b, class_bytes(c));
    last = b;
    ++chain.count;
  }
  if (last) {
    t_free[c] = last->next;
    last->next = nullptr;
  }
  chain.tail = last;
  t_count[c] -= chain.count;
  return chain;
}

// Hands the thread's free lists to the depot when the thread ends. Blocks freed after that on
// this thread (by later thread-local or static destructors) go straight to the depot.
struct ThreadExit {
  ~ThreadExit() {
    for (size_t c = 0; c < kClasses; ++c) Depot::instance().adopt(c, detach(c, t_count[c]));
    t_exited = true;
  }
};

// Registers ThreadExit for this thread (constructed on first use, destroyed at its end).
void note_thread() {
  thread_local ThreadExit exit;
  (void)exit;
}

}  // namespace

void* pool_allocate(size_t bytes) {
  if (bytes > kMaxPooledBytes) return ::operator new(bytes);
  const size_t c = class_of(bytes);
  if (t_exited) return Depot::instance().take_one(c);
  FreeBlock*& head = t_free[c];
  if (head == nullptr) {
    note_thread();
    const FreeChain chain = Depot::instance().refill(c);
    head = chain.head;
    t_count[c] = chain.count;
  }
  FreeBlock* block = head;
  EFFLOW_UNPOISON(block, class_bytes(c));
  head = block->next;
  --t_count[c];
  return block;
}

void pool_free(void* p, size_t bytes) noexcept {
  if (p == nullptr) return;
  if (bytes > kMaxPooledBytes) {
    ::operator delete(p);
    return;
  }
  const size_t c = class_of(bytes);
  auto* block = static_cast<FreeBlock*>(p);
  if (t_exited) {
    block->next = nullptr;
    Depot::instance().adopt(c, FreeChain{block, block, 1});
    return;
  }
  note_thread();
  block->next = t_free[c];
  t_free[c] = block;
  ++t_count[c];
  EFFLOW_POISON(block, class_bytes(c));
  if (t_count[c] > kMaxFreePerThread) Depot::instance().adopt(c, detach(c, kMovedAtOnce));
}

size_t pool_slabs() { return g_slabs.load(std::memory_order_relaxed); }

}  // namespace efflow
