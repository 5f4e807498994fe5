#pragma once
// Typed exceptions of the grainmesh library. The CLI maps each kind to one of
// the documented exit codes (docs/configuration.md, "Exit codes").
#include <stdexcept>
#include <string>

namespace grainmesh {

enum class ExitCode : int {
  kOk = 0,
  kInternal = 1,     // a bug or an unexpected library failure
  kUsage = 2,        // bad command line or configuration
  kInputData = 3,    // unreadable or invalid input files
  kResources = 4,    // memory budget, disk full, cannot write output
  kInterrupted = 5,  // SIGINT/SIGTERM or --max-time
  kVerifyFailed = 6  // the verifier found violations
};

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
  virtual ExitCode exitCode() const noexcept { return ExitCode::kInternal; }
};

// Bad command line, configuration file or option value.
class ConfigError : public Error {
 public:
  using Error::Error;
  ExitCode exitCode() const noexcept override { return ExitCode::kUsage; }
};

// Input data that is missing, unreadable, truncated or violates the conventions.
class InputError : public Error {
 public:
  using Error::Error;
  ExitCode exitCode() const noexcept override { return ExitCode::kInputData; }
};

// Memory budget exceeded, disk full, output not writable.
class ResourceError : public Error {
 public:
  using Error::Error;
  ExitCode exitCode() const noexcept override { return ExitCode::kResources; }
};

// Work stopped on request (signal or time limit) at a unit boundary.
class InterruptedError : public Error {
 public:
  using Error::Error;
  ExitCode exitCode() const noexcept override { return ExitCode::kInterrupted; }
};

}  // namespace grainmesh
