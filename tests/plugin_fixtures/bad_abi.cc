// A library built for another plugin ABI: only its version (and, with BAD_SIZE, its struct
// size) is wrong, so the loader must refuse it before looking at anything else.
#include "efflow/registry/plugin_abi.h"

extern "C" __attribute__((visibility("default"))) const EfflowPluginDescriptor*
efflow_plugin_descriptor(void) {
#ifdef BAD_SIZE
  static const EfflowPluginDescriptor descriptor = {EFFLOW_PLUGIN_ABI_VERSION,
                                                    sizeof(EfflowPluginDescriptor) + 8,
                                                    "bad_size",
                                                    "0.0.0",
                                                    nullptr,
                                                    0,
                                                    sizeof(EfflowPluginEntry)};
#else
  static const EfflowPluginDescriptor descriptor = {
      99, sizeof(EfflowPluginDescriptor), "bad_abi", "0.0.0", nullptr,
      0,  sizeof(EfflowPluginEntry)};
#endif
  return &descriptor;
}
