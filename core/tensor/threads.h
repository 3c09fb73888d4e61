// The one thread setting of efflow and the pool its parallel loops run on. Set it with
// set_num_threads(), the CLI's --threads, or EFFLOW_NUM_THREADS; the default is the number of
// cores the process may run on.
//
// The pool is efflow's own (not OpenMP's): its waiting threads spin only briefly (tens of
// microseconds, enough to catch the next op of a train step) and then block, so a machine that
// is doing something else gets its cores back; and the work of a parallel loop is cut into more
// pieces than threads, claimed one at a time, so a thread the OS has descheduled holds back at
// most one piece while the others take the rest (benchmarks/results/contention.md). A loop
// started inside another (a data-parallel shard's ops) runs on the thread that started it.
// Eigen's GEMM runs single-threaded inside each piece.
#pragma once

#include <cstdint>

#include "efflow/base/function_ref.h"
#include "efflow_export.h"

namespace efflow {

EFFLOW_EXPORT void set_num_threads(int threads);
EFFLOW_EXPORT int num_threads();

// Runs body(begin, end) over [0, n) split into chunks of at least `grain` items, in parallel
// when there is enough work; serial otherwise (no hand-off cost on small loops). The chunks are
// disjoint and cover [0, n); which thread runs which chunk is not fixed. The body is referenced,
// not copied (no allocation): it lives until parallel_for returns.
EFFLOW_EXPORT void parallel_for(int64_t n, int64_t grain, FunctionRef<void(int64_t, int64_t)> body);

// Runs task(0) ... task(count - 1), each once, on up to `threads` threads (the caller's
// included), a task claimed by whichever thread is free next. Returns when all are done; the
// first exception a task threw is rethrown then. Loops inside a task run serially on its thread.
EFFLOW_EXPORT void parallel_tasks(int64_t count, int threads, FunctionRef<void(int64_t)> task);

}  // namespace efflow
