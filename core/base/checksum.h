// FNV-1a, 64 bit: the one checksum of efflow's files (policy bundles, each tensor of a
// checkpoint) and the config hash. Not cryptographic: it finds damage (a flipped bit, a
// truncated or edited byte), not tampering.
#pragma once

#include <cstddef>
#include <cstdint>

namespace efflow {

constexpr uint64_t kFnv1a64Basis = 0xcbf29ce484222325ull;

// The hash of `bytes`, continuing from `hash` (so a sequence of buffers hashes as one).
inline uint64_t fnv1a64(const void* bytes, size_t size, uint64_t hash = kFnv1a64Basis) {
  const auto* p = static_cast<const unsigned char*>(bytes);
  for (size_t i = 0; i < size; ++i) {
    hash ^= p[i];
    hash *= 0x100000001b3ull;
  }
  return hash;
}

}  // namespace efflow
