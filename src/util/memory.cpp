#include "grainmesh/util/memory.hpp"

#include <fmt/format.h>

#include <malloc.h>
#include <sys/mman.h>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

#include "grainmesh/errors.hpp"

namespace grainmesh {
namespace {
int64_t statusField(const char* name) {
  std::ifstream status("/proc/self/status");
  std::string line;
  const std::string prefix = std::string(name) + ":";
  while (std::getline(status, line)) {
    if (line.rfind(prefix, 0) == 0) return std::stoll(line.substr(prefix.size())) * 1024;  // kB
  }
  return 0;
}
}  // namespace

int64_t peakResidentBytes() { return statusField("VmHWM"); }
int64_t residentBytes() { return statusField("VmRSS"); }

void releaseFreeHeap() {
#ifdef __GLIBC__
  malloc_trim(0);
#endif
}

void releaseFileMappings(const std::filesystem::path& file) {
  std::error_code error;
  const std::filesystem::path target = std::filesystem::weakly_canonical(file, error);
  if (error) return;
  std::ifstream maps("/proc/self/maps");
  std::string line;
  while (std::getline(maps, line)) {
    // start-end perms offset dev inode path
    const size_t slash = line.find('/');
    if (slash == std::string::npos || line.compare(slash, std::string::npos, target.string()) != 0) continue;
    uintptr_t start = 0, end = 0;
    if (std::sscanf(line.c_str(), "%lx-%lx", &start, &end) != 2 || end <= start) continue;
    // Read-only shared file pages: dropping them only costs a re-read from
    // the page cache at the next access.
    madvise(reinterpret_cast<void*>(start), end - start, MADV_DONTNEED);
  }
}

std::string formatBytes(int64_t bytes) {
  const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  double value = static_cast<double>(bytes);
  int unit = 0;
  while (value >= 1024.0 && unit < 4) {
    value /= 1024.0;
    ++unit;
  }
  return unit == 0 ? fmt::format("{} B", bytes) : fmt::format("{:.1f} {}", value, units[unit]);
}

int64_t parseBytes(const std::string& text) {
  const std::string expected = "'" + text + "' is not a size; expected e.g. \"2GiB\", \"512MiB\" or a byte count";
  // A decimal number (no sign, no hex), then an optional unit in one word.
  // By hand: <regex> draws GCC 12 maybe-uninitialized warnings.
  size_t pos = 0;
  auto isDigit = [&](size_t at) { return at < text.size() && std::isdigit(static_cast<unsigned char>(text[at])); };
  auto skipDigits = [&] {
    const size_t start = pos;
    while (isDigit(pos)) ++pos;
    return pos > start;
  };
  auto skipSpaces = [&] {
    while (pos < text.size() && std::isspace(static_cast<unsigned char>(text[pos]))) ++pos;
  };
  skipSpaces();
  const size_t numberStart = pos;
  if (!skipDigits()) throw ConfigError(expected);
  if (pos < text.size() && text[pos] == '.') {
    ++pos;
    skipDigits();
  }
  if (pos < text.size() && (text[pos] == 'e' || text[pos] == 'E') && isDigit(pos + 1)) {
    ++pos;
    skipDigits();
  }
  const double number = std::stod(text.substr(numberStart, pos - numberStart));
  skipSpaces();
  std::string unit;
  while (pos < text.size() && std::isalpha(static_cast<unsigned char>(text[pos]))) {
    unit += static_cast<char>(std::tolower(static_cast<unsigned char>(text[pos++])));
  }
  skipSpaces();
  if (pos != text.size()) throw ConfigError(expected);
  double factor = 0;
  if (unit.empty() || unit == "b") factor = 1;
  else if (unit == "k" || unit == "kib") factor = 1024.0;
  else if (unit == "kb") factor = 1e3;
  else if (unit == "m" || unit == "mib") factor = 1024.0 * 1024;
  else if (unit == "mb") factor = 1e6;
  else if (unit == "g" || unit == "gib") factor = 1024.0 * 1024 * 1024;
  else if (unit == "gb") factor = 1e9;
  else if (unit == "t" || unit == "tib") factor = 1024.0 * 1024 * 1024 * 1024;
  else if (unit == "tb") factor = 1e12;
  if (factor == 0 || !std::isfinite(number)) throw ConfigError(expected);
  const double bytes = number * factor;
  constexpr double kLargest = 4611686018427387904.0;  // 2^62: room for sums of budgets
  if (!(bytes < kLargest)) {
    throw ConfigError("'" + text + "' is too large a size; expected at most 4 EiB (4194304 TiB)");
  }
  return static_cast<int64_t>(bytes);
}

}  // namespace grainmesh
