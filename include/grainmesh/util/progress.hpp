#pragma once
// Progress of long work, reported by the library and shown by the CLI (a bar
// on a terminal, periodic plain lines in batch jobs). Library code never
// prints; it only calls a sink.
#include <cstdint>
#include <string_view>

namespace grainmesh {

class ProgressSink {
 public:
  virtual ~ProgressSink() = default;
  virtual void begin(std::string_view task, int64_t total) = 0;
  // `done` is cumulative; sinks throttle output themselves. Thread-safe.
  virtual void update(int64_t done) = 0;
  virtual void end() = 0;
};

// A sink that ignores everything (the default for library calls).
ProgressSink& nullProgress();

}  // namespace grainmesh
