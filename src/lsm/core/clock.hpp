#pragma once
// Wall-clock seconds for the parts' timers. Not the thread cpu clock: that one is a 1.5 us system
// call on this machine (kvm-clock), which made runs of small models 4x slower when read per pass.
#include <chrono>

namespace lsm {

inline double wall_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace lsm
