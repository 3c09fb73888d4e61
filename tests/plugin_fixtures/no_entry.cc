// A shared library without the efflow entry point.
extern "C" __attribute__((visibility("default"))) int efflow_fixture_not_a_plugin() { return 1; }
