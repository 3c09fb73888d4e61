// libFuzzer target: the policy bundle reader (runtime/bundle.h) on the input as it is, and
// again with its trailing checksum made right, so that the fuzzer gets past the checksum into
// the header, the tensor table and the data bounds. Every refusal must be a UserError.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "efflow/runtime/bundle.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace efflow;
  fuzz::attempt([&] { (void)parse_policy_bundle(std::span<const uint8_t>(data, size), "fuzz"); });
  if (size < 8) return 0;
  std::vector<uint8_t> fixed(data, data + size);
  uint64_t h = 0xcbf29ce484222325ull;
  for (size_t i = 0; i < size - 8; ++i) {
    h ^= fixed[i];
    h *= 0x100000001b3ull;
  }
  for (int i = 0; i < 8; ++i) fixed[size - 8 + i] = static_cast<uint8_t>(h >> (8 * i));
  fuzz::attempt([&] {
    const PolicyBundle b = parse_policy_bundle(fixed, "fuzz");
    (void)serialize_policy_bundle(b).size();
  });
  return 0;
}
