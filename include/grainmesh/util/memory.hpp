#pragma once
#include <cstdint>
#include <string>

namespace grainmesh {

// Peak resident set size of this process (VmHWM), in bytes; 0 if unknown.
int64_t peakResidentBytes();
// Current resident set size (VmRSS), in bytes; 0 if unknown.
int64_t residentBytes();
// "1.5 GiB"-style text.
std::string formatBytes(int64_t bytes);
// Parses "2GiB", "512MiB", "1.5 GB", "1000000" (bytes); throws ConfigError.
int64_t parseBytes(const std::string& text);

}  // namespace grainmesh
