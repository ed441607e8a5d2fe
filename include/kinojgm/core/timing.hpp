#pragma once
/// @file
/// Wall-clock helpers for time budgets and statistics (std::chrono::steady_clock), and
/// the calling thread's CPU time (what a computation costs, whatever else runs).

#include <chrono>
#include <ctime>

namespace kinojgm {

/// Measures elapsed wall time since construction or the last reset().
class Stopwatch {
 public:
  using Clock = std::chrono::steady_clock;
  Stopwatch() : start_(Clock::now()) {}
  void reset() { start_ = Clock::now(); }
  /// Seconds since start.
  double seconds() const { return std::chrono::duration<double>(Clock::now() - start_).count(); }
  /// Milliseconds since start.
  double milliseconds() const { return 1e3 * seconds(); }

 private:
  Clock::time_point start_;
};

/// Measures the CPU time the calling thread has used since construction (POSIX
/// CLOCK_THREAD_CPUTIME_ID; elsewhere the process' std::clock). Unlike wall time it does
/// not grow when other threads or processes take the core, so it is the measure of a
/// control step's own cost on a loaded machine. Reported, never decided on.
class ThreadCpuStopwatch {
 public:
  ThreadCpuStopwatch() : start_(now()) {}
  double seconds() const { return now() - start_; }

 private:
  static double now() {
#if defined(CLOCK_THREAD_CPUTIME_ID)
    timespec ts{};
    if (clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts) == 0) return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
#endif
    return static_cast<double>(std::clock()) / CLOCKS_PER_SEC;
  }
  double start_;
};

/// A point in time after which a budgeted computation must stop. A non-positive
/// or infinite budget never expires.
class Deadline {
 public:
  using Clock = std::chrono::steady_clock;
  /// Expires `budget_s` seconds from now; budget_s <= 0 or not finite means never.
  explicit Deadline(double budget_s) : start_(Clock::now()) {
    unlimited_ = !(budget_s > 0.0) || !(budget_s < 1e9);
    if (!unlimited_) {
      end_ = start_ + std::chrono::duration_cast<Clock::duration>(
                          std::chrono::duration<double>(budget_s));
    }
  }
  bool expired() const { return !unlimited_ && Clock::now() >= end_; }
  /// Seconds since the deadline was set.
  double elapsed() const { return std::chrono::duration<double>(Clock::now() - start_).count(); }

 private:
  Clock::time_point start_;
  Clock::time_point end_{};
  bool unlimited_{true};
};

}  // namespace kinojgm
