#pragma once
// The 64-bit hash of the work folder's fingerprints and unit keys
// (docs/formats.md, "Work folder"): FNV-1a's step with prime 1099511628211
// from the offset 1469598103934665603. (The reference FNV-1a offset basis is
// 14695981039346656037; this one is kept because recorded fingerprints and
// unit keys use it.)
#include <cstdint>
#include <string_view>

namespace grainmesh {

constexpr uint64_t kHashOffset = 1469598103934665603ull;

// Continues `hash` over `bytes`.
inline uint64_t hashBytes(std::string_view bytes, uint64_t hash = kHashOffset) {
  for (unsigned char c : bytes) {
    hash ^= c;
    hash *= 1099511628211ull;
  }
  return hash;
}

}  // namespace grainmesh
