#include <spdlog/spdlog.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <mutex>
#include <string>

#include "cli/cli.hpp"
#include "grainmesh/errors.hpp"

namespace grainmesh::cli {
namespace {

using Clock = std::chrono::steady_clock;

class ConsoleProgress final : public ProgressSink {
 public:
  ConsoleProgress(bool terminal, bool enabled, OnInterrupt onInterrupt)
      : terminal_(terminal), enabled_(enabled), onInterrupt_(onInterrupt) {}

  void begin(std::string_view task, int64_t total) override {
    stopIfInterrupted();
    std::lock_guard lock(mutex_);
    task_ = task;
    total_ = total;
    done_ = 0;
    start_ = last_ = Clock::now();
  }

  void update(int64_t done) override {
    stopIfInterrupted();
    std::lock_guard lock(mutex_);
    done_ = done;
    const auto now = Clock::now();
    // A terminal bar redraws 5 times a second; batch logs get a line every 10 s.
    const auto interval = terminal_ ? std::chrono::milliseconds(200) : std::chrono::milliseconds(10000);
    if (!enabled_ || now - last_ < interval) return;
    last_ = now;
    draw(now, false);
  }

  void end() override {
    std::lock_guard lock(mutex_);
    if (!enabled_) return;
    const double seconds = std::chrono::duration<double>(Clock::now() - start_).count();
    if (terminal_) std::fprintf(stderr, "\r\033[K");
    spdlog::debug("{}: done in {:.1f} s", task_, seconds);
  }

 private:
  void stopIfInterrupted() const {
    if (onInterrupt_ == OnInterrupt::kThrow && interruptFlag().load(std::memory_order_relaxed)) {
      throw InterruptedError("interrupted by a signal; nothing was written");
    }
  }

  void draw(Clock::time_point now, bool) {
    const double seconds = std::chrono::duration<double>(now - start_).count();
    const double fraction = total_ > 0 ? static_cast<double>(done_) / static_cast<double>(total_) : 0.0;
    const double rate = seconds > 0 ? static_cast<double>(done_) / seconds : 0.0;
    const double eta = rate > 0 ? static_cast<double>(total_ - done_) / rate : 0.0;
    if (terminal_) {
      const int width = 30;
      const int filled = static_cast<int>(fraction * width);
      std::string bar(filled, '#');
      bar.resize(width, '.');
      std::fprintf(stderr, "\r\033[K%s [%s] %3.0f%% %.3g/s ETA %.0f s", task_.c_str(), bar.c_str(),
                   fraction * 100.0, rate, eta);
      std::fflush(stderr);
    } else {
      spdlog::info("{}: {}/{} ({:.0f}%), {:.3g}/s, ETA {:.0f} s", task_, done_, total_, fraction * 100.0, rate,
                   eta);
    }
  }

  std::mutex mutex_;
  bool terminal_, enabled_;
  OnInterrupt onInterrupt_;
  std::string task_;
  int64_t total_ = 0, done_ = 0;
  Clock::time_point start_, last_;
};

}  // namespace

std::unique_ptr<ProgressSink> makeProgressSink(const GlobalOptions& options, OnInterrupt onInterrupt) {
  return std::make_unique<ConsoleProgress>(::isatty(STDERR_FILENO) == 1,
                                           !options.noProgress && options.verbosity >= 0, onInterrupt);
}

}  // namespace grainmesh::cli
