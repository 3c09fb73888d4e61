// The one thread setting of efflow. It is honoured by Eigen's GEMM and by the engine's own
// loops (OpenMP). Set it with set_num_threads(), the CLI's --threads, or EFFLOW_NUM_THREADS;
// the default is the number of cores.
#pragma once

#include <cstdint>
#include <functional>

#include "efflow_export.h"

namespace efflow {

EFFLOW_EXPORT void set_num_threads(int threads);
EFFLOW_EXPORT int num_threads();

// Runs body(begin, end) over [0, n) split into chunks of at least `grain` items, in parallel
// when there is enough work; serial otherwise (no thread start-up cost on small loops).
EFFLOW_EXPORT void parallel_for(int64_t n, int64_t grain,
                                const std::function<void(int64_t, int64_t)>& body);

}  // namespace efflow
