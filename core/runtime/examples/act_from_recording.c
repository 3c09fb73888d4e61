/* Drives an efflow policy bundle through recorded observations, with nothing but the runtime's
 * C API (libefflow_runtime): the shape of a robot's own control loop.
 *
 *   act_from_recording POLICY.efpb RECORDING.txt [NFE]
 *
 * RECORDING.txt holds one control step per line: the values of every input of the policy, in
 * the order the policy lists them (printed on stderr), whitespace-separated; lines starting
 * with '#' are comments. Prints the action of each step on stdout, one line of 7 values
 * (%.17g, so that they compare exactly). Build against an install:
 *   cc -std=c99 act_from_recording.c $(pkg-config --cflags --libs efflow-runtime)
 */
#include <efflow/runtime/c_api.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_INPUTS 64

static int fail(efflow_policy* policy, const char* what) {
  fprintf(stderr, "act_from_recording: %s: %s\n", what, efflow_policy_error(policy));
  efflow_policy_close(policy);
  return 1;
}

int main(int argc, char** argv) {
  if (argc < 3 || argc > 4) {
    fprintf(stderr, "usage: %s POLICY.efpb RECORDING.txt [NFE]\n", argv[0]);
    return 2;
  }
  char error[1024];
  efflow_policy* policy = NULL;
  if (efflow_policy_open(argv[1], &policy, error, sizeof error) != EFFLOW_OK) {
    fprintf(stderr, "act_from_recording: %s\n", error);
    return 2;
  }
  size_t inputs = 0, dim = 0;
  efflow_policy_input_count(policy, &inputs);
  efflow_policy_action_dim(policy, &dim);
  if (inputs > MAX_INPUTS || dim > 16) return fail(policy, "too many inputs");
  const char* names[MAX_INPUTS];
  size_t counts[MAX_INPUTS], total = 0;
  for (size_t i = 0; i < inputs; ++i) {
    efflow_dtype dtype;
    if (efflow_policy_input(policy, i, &names[i], &dtype, NULL, NULL, &counts[i]) != EFFLOW_OK) {
      return fail(policy, "input");
    }
    if (dtype != EFFLOW_DTYPE_FLOAT32) return fail(policy, "camera inputs are not recorded here");
    fprintf(stderr, "input %zu: %s (%zu values)\n", i, names[i], counts[i]);
    total += counts[i];
  }
  if (argc == 4 && efflow_policy_set_nfe(policy, atoi(argv[3])) != EFFLOW_OK) {
    return fail(policy, "set_nfe");
  }
  FILE* recording = fopen(argv[2], "r");
  if (!recording) {
    fprintf(stderr, "act_from_recording: %s: cannot open\n", argv[2]);
    efflow_policy_close(policy);
    return 2;
  }
  float* values = malloc(total * sizeof(float));
  if (!values) return fail(policy, "out of memory");
  if (efflow_policy_reset(policy, 0) != EFFLOW_OK) return fail(policy, "reset");
  char line[1 << 16];
  int step = 0, status = 0;
  while (fgets(line, sizeof line, recording)) {
    if (line[0] == '#' || line[0] == '\n') continue;
    char* cursor = line;
    for (size_t k = 0; k < total; ++k) {
      char* end = NULL;
      values[k] = strtof(cursor, &end);
      if (end == cursor) {
        fprintf(stderr, "act_from_recording: %s: step %d has fewer than %zu values\n", argv[2],
                step, total);
        status = 2;
        break;
      }
      cursor = end;
    }
    if (status) break;
    size_t offset = 0;
    for (size_t i = 0; i < inputs; ++i) {
      if (efflow_policy_set_input_f32(policy, names[i], values + offset, counts[i]) != EFFLOW_OK) {
        status = fail(policy, "set_input");
        policy = NULL;
        break;
      }
      offset += counts[i];
    }
    if (status) break;
    double action[16];
    if (efflow_policy_act(policy, action, dim) != EFFLOW_OK) {
      status = fail(policy, "act");
      policy = NULL;
      break;
    }
    for (size_t d = 0; d < dim; ++d) printf(d ? " %.17g" : "%.17g", action[d]);
    printf("\n");
    ++step;
  }
  free(values);
  fclose(recording);
  efflow_policy_close(policy);
  return status;
}
