// A library built for another plugin ABI: only its version (or, with BAD_SIZE, its descriptor
// size; with BAD_PARAM_SPEC_SIZE, its ParamSpec size) is wrong, so the loader must refuse it
// before looking at anything else.
#include "efflow/registry/plugin_abi.h"

extern "C" __attribute__((visibility("default"))) const EfflowPluginDescriptor*
efflow_plugin_descriptor(void) {
#if defined(BAD_SIZE)
  static const EfflowPluginDescriptor descriptor = {EFFLOW_PLUGIN_ABI_VERSION,
                                                    sizeof(EfflowPluginDescriptor) + 8,
                                                    "bad_size",
                                                    "0.0.0",
                                                    nullptr,
                                                    0,
                                                    sizeof(EfflowPluginEntry),
                                                    sizeof(efflow::ParamSpec)};
#elif defined(BAD_PARAM_SPEC_SIZE)
  static const EfflowPluginDescriptor descriptor = {EFFLOW_PLUGIN_ABI_VERSION,
                                                    sizeof(EfflowPluginDescriptor),
                                                    "bad_param_spec_size",
                                                    "0.0.0",
                                                    nullptr,
                                                    0,
                                                    sizeof(EfflowPluginEntry),
                                                    sizeof(efflow::ParamSpec) - 8};
#else
  static const EfflowPluginDescriptor descriptor = {99,
                                                    sizeof(EfflowPluginDescriptor),
                                                    "bad_abi",
                                                    "0.0.0",
                                                    nullptr,
                                                    0,
                                                    sizeof(EfflowPluginEntry),
                                                    sizeof(efflow::ParamSpec)};
#endif
  return &descriptor;
}
