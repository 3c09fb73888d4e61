// A library that dlopen cannot load: it needs a symbol nothing defines.
extern "C" int efflow_fixture_symbol_nobody_defines();
extern "C" __attribute__((visibility("default"))) int efflow_fixture_uses_missing() {
  return efflow_fixture_symbol_nobody_defines();
}
