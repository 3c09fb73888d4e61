/* The efflow runtime's C API (C99): open a policy bundle that `efflow export` wrote, give it the
 * robot's observations at each control step and apply the action it returns. One handle per
 * control loop; a handle is not shared between threads. No call throws or aborts on bad input:
 * each returns a status, and efflow_policy_error() says what went wrong in one line.
 *
 *   efflow_policy* policy;
 *   char error[512];
 *   if (efflow_policy_open("policy.efpb", &policy, error, sizeof error) != EFFLOW_OK) { ... }
 *   efflow_policy_reset(policy, 42);
 *   for (;;) {
 *     efflow_policy_set_input_f32(policy, "robot0_eef_pos", eef_pos, 3);   // every input
 *     ...
 *     double action[7];
 *     if (efflow_policy_act(policy, action, 7) != EFFLOW_OK) { puts(efflow_policy_error(policy)); }
 *     apply(action);   // [x, y, z, axis-angle (3), gripper -1 open .. +1 closed]
 *   }
 *   efflow_policy_close(policy);
 *
 * The policy decides every chunk_length steps (it samples its candidates then) and returns the
 * next action of that chunk in between, so most calls cost microseconds.
 * Link: -lefflow_runtime (find_package(efflow COMPONENTS runtime) or pkg-config efflow-runtime).
 */
#ifndef EFFLOW_RUNTIME_C_API_H
#define EFFLOW_RUNTIME_C_API_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define EFFLOW_RUNTIME_API_VERSION 1

#if defined(__GNUC__)
#define EFFLOW_RUNTIME_API __attribute__((visibility("default")))
#else
#define EFFLOW_RUNTIME_API
#endif

typedef struct efflow_policy efflow_policy;

typedef enum efflow_status {
  EFFLOW_OK = 0,
  EFFLOW_ERROR_ARGUMENT =
      1,                    /* a NULL pointer, an unknown input, a wrong size, a non-finite value */
  EFFLOW_ERROR_BUNDLE = 2,  /* the file: missing, damaged, a newer format, a plugin not found */
  EFFLOW_ERROR_STATE = 3,   /* act before reset, or before every input was given */
  EFFLOW_ERROR_INTERNAL = 4 /* a bug in efflow or a plugin; the message says where */
} efflow_status;

typedef enum efflow_dtype { EFFLOW_DTYPE_FLOAT32 = 0, EFFLOW_DTYPE_UINT8 = 1 } efflow_dtype;

/* The API version of the library the program runs with (EFFLOW_RUNTIME_API_VERSION of its
 * headers when they match). */
EFFLOW_RUNTIME_API int efflow_runtime_api_version(void);

/* Opens a bundle. On failure *out is NULL and `error` (when not NULL) holds the message,
 * truncated to error_size bytes with a terminating NUL. */
EFFLOW_RUNTIME_API efflow_status efflow_policy_open(const char* path, efflow_policy** out,
                                                    char* error, size_t error_size);
/* NULL is ignored. */
EFFLOW_RUNTIME_API void efflow_policy_close(efflow_policy* policy);
/* The message of the last failed call on this handle ("" after a successful one). Valid until
 * the next call on the handle. A NULL handle gives a fixed message. */
EFFLOW_RUNTIME_API const char* efflow_policy_error(const efflow_policy* policy);

/* The observations the policy needs at every step, in the bundle's order. `name` and `shape`
 * stay valid while the handle is open; `count` is the number of values (the product of the
 * shape). */
EFFLOW_RUNTIME_API efflow_status efflow_policy_input_count(const efflow_policy* policy,
                                                           size_t* count);
EFFLOW_RUNTIME_API efflow_status efflow_policy_input(const efflow_policy* policy, size_t index,
                                                     const char** name, efflow_dtype* dtype,
                                                     size_t* rank, const int64_t** shape,
                                                     size_t* count);
/* Values of one action (7) and actions executed per decision. */
EFFLOW_RUNTIME_API efflow_status efflow_policy_action_dim(const efflow_policy* policy, size_t* dim);
EFFLOW_RUNTIME_API efflow_status efflow_policy_chunk_length(const efflow_policy* policy,
                                                            size_t* steps);
EFFLOW_RUNTIME_API efflow_status efflow_policy_nfe(const efflow_policy* policy, int* nfe);

/* A new episode: forgets the history and the pending actions and the given inputs; the
 * sampling noise comes from `seed` alone, so an episode is deterministic for a seed. */
EFFLOW_RUNTIME_API efflow_status efflow_policy_reset(efflow_policy* policy, uint64_t seed);
/* Function evaluations per decision from the next decision on (the bundle's default until
 * then); the sampler may refuse a count at the next act (DDPM runs its whole chain). */
EFFLOW_RUNTIME_API efflow_status efflow_policy_set_nfe(efflow_policy* policy, int nfe);

/* This step's value of one input, copied: `count` values in row-major order of its shape. */
EFFLOW_RUNTIME_API efflow_status efflow_policy_set_input_f32(efflow_policy* policy,
                                                             const char* name, const float* values,
                                                             size_t count);
EFFLOW_RUNTIME_API efflow_status efflow_policy_set_input_u8(efflow_policy* policy, const char* name,
                                                            const uint8_t* values, size_t count);
/* One control step with the inputs given since reset (each at least once; the last value
 * given counts): writes the action to apply now into action[0 .. dim). `capacity` is the size
 * of `action`. */
EFFLOW_RUNTIME_API efflow_status efflow_policy_act(efflow_policy* policy, double* action,
                                                   size_t capacity);

#ifdef __cplusplus
}
#endif

#endif /* EFFLOW_RUNTIME_C_API_H */
