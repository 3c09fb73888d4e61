/* A program that links libefflow_runtime alone, as a robot's controller does, opens a policy
 * bundle (which loads the plugins the policy is made of) and then lists the libraries in its
 * address space: none of the simulator's, dataset's, config files' or plots' may be there. The
 * task plugins beside the policy's components link libefflow_sim; the registry must leave them
 * out (core/registry/registry.h) rather than load Bullet and OpenCV into the controller.
 *   runtime_loads_no_simulator POLICY.efpb        exit 0, or 1 naming what was loaded */
#include <stdio.h>
#include <string.h>

#include "efflow/runtime/c_api.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    fprintf(stderr, "usage: %s POLICY.efpb\n", argv[0]);
    return 2;
  }
  char error[1024];
  efflow_policy* policy = NULL;
  if (efflow_policy_open(argv[1], &policy, error, sizeof error) != EFFLOW_OK) {
    fprintf(stderr, "open: %s\n", error);
    return 1;
  }
  static const char* const forbidden[] = {"libefflow_sim",  "libefflow_data", "libefflow_config",
                                          "libefflow_train", "libefflow_lab",  "libBullet",
                                          "libLinearMath",  "libopencv",      "libhdf5",
                                          "libyaml-cpp",    "libplplot",      "efflow_plugin_lift"};
  FILE* maps = fopen("/proc/self/maps", "r");
  if (maps == NULL) {
    perror("/proc/self/maps");
    return 1;
  }
  char line[4096];
  int found = 0, policy_layer = 0;
  while (fgets(line, sizeof line, maps) != NULL) {
    if (strstr(line, "libefflow_policy") != NULL) policy_layer = 1;
    for (size_t i = 0; i < sizeof forbidden / sizeof forbidden[0]; ++i) {
      if (strstr(line, forbidden[i]) != NULL) {
        printf("loaded: %s", line);
        found = 1;
      }
    }
  }
  fclose(maps);
  efflow_policy_close(policy);
  if (!policy_layer) {
    printf("libefflow_policy is not mapped: /proc/self/maps was not read as expected\n");
    return 1;
  }
  return found;
}
