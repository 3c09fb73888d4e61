#include "efflow/tensor/block_pool.h"

#include <array>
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

size_t class_of(size_t bytes) { return bytes == 0 ? 0 : (bytes - 1) / kGranule; }
size_t class_bytes(size_t c) { return (c + 1) * kGranule; }

// A free block holds the next free block of its list.
struct FreeBlock {
  FreeBlock* next;
};

// What outlives the threads: the slabs (so that leak checkers see them referenced) and the free
// lists of threads that have exited, which the living threads take over before carving slabs.
class Depot {
 public:
  static Depot& instance() {
    static Depot* depot = new Depot();  // never destroyed: blocks are freed during exit
    return *depot;
  }
  // A list of free blocks of class c: an exited thread's, else a new slab's.
  FreeBlock* refill(size_t c) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (FreeBlock* list = orphans_[c]) {
      orphans_[c] = nullptr;
      return list;
    }
    const size_t size = class_bytes(c);
    char* slab = static_cast<char*>(::operator new(size* kBlocksPerSlab));
    slabs_.push_back(slab);
    FreeBlock* head = nullptr;
    for (size_t i = kBlocksPerSlab; i-- > 0;) {
      auto* block = reinterpret_cast<FreeBlock*>(slab + i * size);
      block->next = head;
      head = block;
    }
    return head;
  }
  // One block of class c, for a thread that has ended.
  void* take_one(size_t c) {
    FreeBlock* list = refill(c);
    FreeBlock* rest = list->next;
    adopt(c, rest);
    return list;
  }
  void adopt(size_t c, FreeBlock* list) {
    if (list == nullptr) return;
    std::lock_guard<std::mutex> lock(mutex_);
    FreeBlock* tail = list;
    while (tail->next) tail = tail->next;
    tail->next = orphans_[c];
    orphans_[c] = list;
  }

 private:
  std::mutex mutex_;
  std::vector<char*> slabs_;
  std::array<FreeBlock*, kClasses> orphans_{};
};

// This thread's free lists: trivially destructible, so that they can still be read while the
// thread's (and at exit, the program's) other objects are destroyed.
thread_local std::array<FreeBlock*, kClasses> t_free{};
thread_local bool t_exited = false;

// Hands the thread's free lists to the depot when the thread ends. Blocks freed after that on
// this thread (by later thread-local or static destructors) go straight to the depot.
struct ThreadExit {
  ~ThreadExit() {
    for (size_t c = 0; c < kClasses; ++c) {
      // Poisoned on the list; the depot reads their links.
      for (FreeBlock* b = t_free[c]; b; b = b->next) EFFLOW_UNPOISON(b, class_bytes(c));
      Depot::instance().adopt(c, t_free[c]);
      t_free[c] = nullptr;
    }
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
    head = Depot::instance().refill(c);
  }
  FreeBlock* block = head;
  EFFLOW_UNPOISON(block, class_bytes(c));
  head = block->next;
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
    Depot::instance().adopt(c, block);
    return;
  }
  note_thread();
  block->next = t_free[c];
  t_free[c] = block;
  EFFLOW_POISON(block, class_bytes(c));
}

}  // namespace efflow
