#include "lsm/core/threads.hpp"

#include <cstdlib>
#if defined(_OPENMP)
#include <omp.h>
#endif

namespace lsm {
namespace {
int current = default_threads();
}  // namespace

void set_threads(int n) {
  if (n < 1) n = 1;
#if defined(_OPENMP)
  current = n;
  omp_set_num_threads(n);
#else
  current = 1;
#endif
}

int threads() { return current; }

bool threads_available() {
#if defined(_OPENMP)
  return true;
#else
  return false;
#endif
}

int threads_from_environment() {
  const char* s = std::getenv("LSM_THREADS");
  if (!s || !*s) return 0;
  char* end = nullptr;
  const long n = std::strtol(s, &end, 10);
  return (end && *end == '\0' && n >= 1 && n <= 4096) ? static_cast<int>(n) : -1;
}

int default_threads() { return std::max(1, threads_from_environment()); }

}  // namespace lsm
