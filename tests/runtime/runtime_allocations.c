/* Heap allocations inside efflow_policy_act, counted as a robot's controller would see them: the
 * program defines the malloc family (forwarding to glibc's), so every allocation of the process
 * passes through it, operator new and Eigen's buffers included. It drives the fixture bundle
 * through its recording for several episodes (a reset at each wrap), then counts the
 * allocations of the calls after the first episode:
 *   - executed steps (the calls that return the next action of the window) must make none;
 *   - a decision (the calls that sample candidates) at most MAX_PER_DECISION (the suite passes
 *     0: none; benchmarks/results/runtime.md says where the last ones went).
 *   runtime_allocations POLICY.efpb RECORDING.txt MAX_PER_DECISION    exit 0, or 1 saying why */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "efflow/runtime/c_api.h"

void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);

static int counting = 0;
static long allocations = 0;

void* malloc(size_t n) {
  allocations += counting;
  return __libc_malloc(n);
}
void* calloc(size_t n, size_t size) {
  allocations += counting;
  return __libc_calloc(n, size);
}
void* realloc(void* p, size_t n) {
  allocations += counting;
  return __libc_realloc(p, n);
}
void* memalign(size_t align, size_t n) {
  allocations += counting;
  return __libc_memalign(align, n);
}
void* aligned_alloc(size_t align, size_t n) {
  allocations += counting;
  return __libc_memalign(align, n);
}
int posix_memalign(void** out, size_t align, size_t n) {
  allocations += counting;
  void* p = __libc_memalign(align, n);
  if (p == NULL) return ENOMEM;
  *out = p;
  return 0;
}

#define MAX_VALUES 4096
#define MAX_STEPS 512

static float steps[MAX_STEPS][MAX_VALUES];

int main(int argc, char** argv) {
  if (argc != 4) {
    fprintf(stderr, "usage: %s POLICY.efpb RECORDING.txt MAX_PER_DECISION\n", argv[0]);
    return 2;
  }
  const long ceiling = strtol(argv[3], NULL, 10);
  char error[1024];
  efflow_policy* policy = NULL;
  if (efflow_policy_open(argv[1], &policy, error, sizeof error) != EFFLOW_OK) {
    fprintf(stderr, "open: %s\n", error);
    return 1;
  }
  size_t inputs = 0, chunk = 0, total = 0;
  efflow_policy_input_count(policy, &inputs);
  efflow_policy_chunk_length(policy, &chunk);
  const char* names[64];
  size_t counts[64];
  if (inputs > 64) return 1;
  for (size_t i = 0; i < inputs; ++i) {
    efflow_dtype dtype;
    efflow_policy_input(policy, i, &names[i], &dtype, NULL, NULL, &counts[i]);
    total += counts[i];
  }
  if (total > MAX_VALUES) return 1;
  FILE* in = fopen(argv[2], "r");
  if (in == NULL) {
    perror(argv[2]);
    return 1;
  }
  size_t n_steps = 0;
  static char line[1 << 16];
  while (n_steps < MAX_STEPS && fgets(line, sizeof line, in) != NULL) {
    if (line[0] == '#' || line[0] == '\n') continue;
    char* at = line;
    for (size_t v = 0; v < total; ++v) steps[n_steps][v] = strtof(at, &at);
    ++n_steps;
  }
  fclose(in);
  if (n_steps == 0) return 1;

  double action[7];
  long decision_max = 0, executed_total = 0, decisions = 0, executed = 0;
  const int episodes = 3;
  for (int episode = 0; episode < episodes; ++episode) {
    efflow_policy_reset(policy, (uint64_t)episode);
    for (size_t s = 0; s < n_steps; ++s) {
      size_t offset = 0;
      for (size_t i = 0; i < inputs; ++i) {
        efflow_policy_set_input_f32(policy, names[i], steps[s] + offset, counts[i]);
        offset += counts[i];
      }
      allocations = 0;
      counting = episode > 0; /* the first episode warms the caches up */
      const efflow_status status = efflow_policy_act(policy, action, 7);
      counting = 0;
      if (status != EFFLOW_OK) {
        fprintf(stderr, "act: %s\n", efflow_policy_error(policy));
        return 1;
      }
      if (episode == 0) continue;
      if (s % chunk == 0) {
        ++decisions;
        if (allocations > decision_max) decision_max = allocations;
      } else {
        ++executed;
        executed_total += allocations;
      }
    }
  }
  efflow_policy_close(policy);
  printf("%ld decisions: at most %ld allocations each; %ld executed steps: %ld allocations\n",
         decisions, decision_max, executed, executed_total);
  if (executed_total != 0) {
    printf("executed steps allocated\n");
    return 1;
  }
  if (decision_max > ceiling) {
    printf("a decision allocated %ld times, more than the ceiling of %ld\n", decision_max, ceiling);
    return 1;
  }
  return 0;
}
