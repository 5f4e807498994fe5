#pragma once
#include <cstdint>
#include <filesystem>
#include <string>

namespace grainmesh {

// Peak resident set size of this process (VmHWM), in bytes; 0 if unknown.
int64_t peakResidentBytes();
// Current resident set size (VmRSS), in bytes; 0 if unknown.
int64_t residentBytes();
// Returns the heap's free pages to the system (glibc's malloc_trim). The
// worker threads' arenas keep what a stage freed, so without it the next
// stage's peak stands on that garbage. Once per stage: after every unit of
// work it cost a third more time (pages freed, then faulted in again).
void releaseFreeHeap();
// Drops every mapping of `file` from this process's resident set (an LMDB
// store's data.mdb: LMDB leaves the pages it reads or writes mapped); no
// effect when it is not mapped. Costs a page-cache re-read at the next access.
void releaseFileMappings(const std::filesystem::path& file);
// "1.5 GiB"-style text.
std::string formatBytes(int64_t bytes);
// Parses "2GiB", "512MiB", "1.5 GB", "1000000" (bytes); throws ConfigError.
int64_t parseBytes(const std::string& text);

}  // namespace grainmesh
