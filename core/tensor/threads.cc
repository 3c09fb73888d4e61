#include "efflow/tensor/threads.h"

#include <omp.h>

#include <Eigen/Core>
#include <cstdlib>
#include <string>

#include "efflow/tensor/error.h"

namespace efflow {
namespace {

int initial_threads() {
  if (const char* env = std::getenv("EFFLOW_NUM_THREADS")) {
    int n = std::atoi(env);
    if (n > 0) return n;
    throw UserError(std::string("EFFLOW_NUM_THREADS: expected a positive integer, got '") + env +
                    "'");
  }
  return omp_get_num_procs();
}

int& thread_setting() {
  static int threads = [] {
    int n = initial_threads();
    omp_set_num_threads(n);
    Eigen::setNbThreads(n);
    return n;
  }();
  return threads;
}

}  // namespace

void set_num_threads(int threads) {
  EFFLOW_CHECK(threads > 0) << "set_num_threads: " << threads;
  thread_setting() = threads;
  omp_set_num_threads(threads);
  Eigen::setNbThreads(threads);
}

int num_threads() { return thread_setting(); }

void parallel_for(int64_t n, int64_t grain, const std::function<void(int64_t, int64_t)>& body) {
  if (n <= 0) return;
  const int threads = num_threads();
  if (threads <= 1 || n <= grain || omp_in_parallel()) {
    body(0, n);
    return;
  }
  const int64_t chunks = std::min<int64_t>(threads, (n + grain - 1) / grain);
#pragma omp parallel for num_threads(chunks) schedule(static)
  for (int64_t c = 0; c < chunks; ++c) {
    const int64_t begin = n * c / chunks;
    const int64_t end = n * (c + 1) / chunks;
    body(begin, end);
  }
}

}  // namespace efflow
