#include "efflow/tensor/threads.h"

#include <sched.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <exception>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "efflow/base/error.h"

namespace efflow {
namespace {

// The cores this process may run on (its affinity mask: a Slurm job's share, taskset).
int cores_available() {
  cpu_set_t set;
  if (sched_getaffinity(0, sizeof set, &set) == 0) return std::max(1, CPU_COUNT(&set));
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

int initial_threads() {
  if (const char* env = std::getenv("EFFLOW_NUM_THREADS")) {
    // The whole value, digits only ("2abc" is not 2), at most 1024.
    const std::string text = env;
    const bool digits = !text.empty() && text.size() <= 4 &&
                        text.find_first_not_of("0123456789") == std::string::npos;
    const int n = digits ? std::stoi(text) : 0;
    if (n > 0 && n <= 1024) return n;
    throw UserError(std::string("EFFLOW_NUM_THREADS: expected an integer 1..1024, got '") + env +
                    "'");
  }
  return cores_available();
}

int& thread_setting() {
  static int threads = initial_threads();
  return threads;
}

// How long a thread that has nothing to do spins before it blocks: long enough to catch the
// next op of a train step (they follow each other within microseconds), short enough that a
// busy machine loses almost nothing to it.
constexpr auto kSpin = std::chrono::microseconds(50);

inline void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#else
  std::this_thread::yield();
#endif
}

// True on a thread that is running pool tasks (a worker, or a caller inside its own job): loops
// it starts run serially on it.
thread_local bool in_pool_task = false;

// One job at a time: a caller publishes it, the workers it wants join, and every participant
// claims task indices from one counter until none are left.
class Pool {
 public:
  static Pool& instance() {
    // Never destroyed: its workers block forever at exit instead of racing static destructors.
    static Pool* pool = new Pool;
    return *pool;
  }

  void run(int64_t count, int threads, FunctionRef<void(int64_t)> task) {
    std::unique_lock<std::mutex> one_job(run_mutex_, std::try_to_lock);
    // Busy with another caller's job (rollout workers, say): this one runs on its own thread.
    if (!one_job.owns_lock()) return run_inline(count, task);
    const int helpers = static_cast<int>(std::min<int64_t>(threads - 1, count - 1));
    {
      std::lock_guard<std::mutex> lock(mutex_);
      while (static_cast<int>(workers_.size()) < helpers) {
        workers_.emplace_back([this] { worker_loop(); });
        workers_.back().detach();
      }
      task_ = &task;
      count_ = count;
      next_.store(0, std::memory_order_relaxed);
      done_.store(0, std::memory_order_relaxed);
      wanted_ = helpers;
      joined_ = 0;
      open_ = true;
      error_ = nullptr;
      generation_.fetch_add(1, std::memory_order_release);
    }
    wake_.notify_all();
    in_pool_task = true;
    work();
    in_pool_task = false;
    // The caller has claimed its last task; wait for the helpers' (spin, then block).
    const auto spin_until = std::chrono::steady_clock::now() + kSpin;
    while (done_.load(std::memory_order_acquire) < count &&
           std::chrono::steady_clock::now() < spin_until) {
      cpu_relax();
    }
    std::exception_ptr error;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      open_ = false;  // a helper waking up now finds the job closed
      finished_.wait(
          lock, [&] { return done_.load(std::memory_order_acquire) == count && active_ == 0; });
      error = error_;
      error_ = nullptr;
      task_ = nullptr;
    }
    if (error) std::rethrow_exception(error);
  }

  static void run_inline(int64_t count, FunctionRef<void(int64_t)> task) {
    const bool outer = in_pool_task;
    in_pool_task = true;
    std::exception_ptr error;
    for (int64_t i = 0; i < count; ++i) {
      try {
        task(i);
      } catch (...) {
        if (!error) error = std::current_exception();
      }
    }
    in_pool_task = outer;
    if (error) std::rethrow_exception(error);
  }

 private:
  Pool() = default;

  void worker_loop() {
    in_pool_task = true;
    uint64_t seen = 0;  // jobs start at generation 1: a worker made for a job joins it
    for (;;) {
      const auto spin_until = std::chrono::steady_clock::now() + kSpin;
      while (generation_.load(std::memory_order_acquire) == seen &&
             std::chrono::steady_clock::now() < spin_until) {
        cpu_relax();
      }
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [&] { return generation_.load(std::memory_order_relaxed) != seen; });
      seen = generation_.load(std::memory_order_relaxed);
      if (!open_ || joined_ >= wanted_) continue;
      ++joined_;
      ++active_;
      lock.unlock();
      work();
      lock.lock();
      if (--active_ == 0) finished_.notify_all();
    }
  }

  // Claims and runs tasks of the current job until none are left.
  void work() {
    FunctionRef<void(int64_t)> task = *task_;
    const int64_t count = count_;
    for (int64_t i; (i = next_.fetch_add(1, std::memory_order_relaxed)) < count;) {
      try {
        task(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex_);
        if (!error_) error_ = std::current_exception();
      }
      done_.fetch_add(1, std::memory_order_release);
    }
  }

  std::mutex run_mutex_;  // held by the caller whose job is running
  std::mutex mutex_;      // the job's fields below, joined_ and active_
  std::condition_variable wake_, finished_;
  std::vector<std::thread> workers_;
  std::atomic<uint64_t> generation_{0};
  const FunctionRef<void(int64_t)>* task_ = nullptr;
  int64_t count_ = 0;
  std::atomic<int64_t> next_{0}, done_{0};
  int wanted_ = 0, joined_ = 0, active_ = 0;
  bool open_ = false;
  std::mutex error_mutex_;
  std::exception_ptr error_;
};

}  // namespace

void set_num_threads(int threads) {
  EFFLOW_CHECK(threads > 0) << "set_num_threads: " << threads;
  thread_setting() = threads;
}

int num_threads() { return thread_setting(); }

void parallel_tasks(int64_t count, int threads, FunctionRef<void(int64_t)> task) {
  if (count <= 0) return;
  if (threads <= 1 || count == 1 || in_pool_task) return Pool::run_inline(count, task);
  Pool::instance().run(count, threads, task);
}

void parallel_for(int64_t n, int64_t grain, FunctionRef<void(int64_t, int64_t)> body) {
  if (n <= 0) return;
  const int threads = num_threads();
  grain = std::max<int64_t>(1, grain);
  if (threads <= 1 || n <= grain || in_pool_task) {
    body(0, n);
    return;
  }
  // More chunks than threads, so that a descheduled thread strands little of the loop.
  const int64_t chunks = std::min<int64_t>(4 * threads, n / grain);
  parallel_tasks(chunks, threads, [&](int64_t c) { body(n * c / chunks, n * (c + 1) / chunks); });
}

}  // namespace efflow
