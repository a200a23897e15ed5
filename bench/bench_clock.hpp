#pragma once
// Clocks and memory figures shared by the benchmarks (Linux).
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <string>

namespace lsm::bench {

inline double cpu_seconds(clockid_t clock) {
  timespec ts{};
  clock_gettime(clock, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// CPU time of this thread: on a shared machine the wall time also counts the time the scheduler
// gave the core to someone else.
inline double thread_cpu_seconds() { return cpu_seconds(CLOCK_THREAD_CPUTIME_ID); }

// CPU time of all this process's threads (the threaded runs).
inline double process_cpu_seconds() { return cpu_seconds(CLOCK_PROCESS_CPUTIME_ID); }

// Resident set size of this process in bytes, or -1.
inline long long vm_rss_bytes() {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::atoll(line.c_str() + 6) * 1024;
  return -1;
}

}  // namespace lsm::bench
