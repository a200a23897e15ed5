#pragma once
// Threads of the stepper's loops (OpenMP when built with it). Results never depend on the count:
// every loop that sums does so over fixed blocks of `sum_block` items, whatever the threads, and
// adds the block sums in block order; forces are added to each particle in bond / pair order.
#include <algorithm>
#include <cstddef>

namespace lsm {

inline constexpr std::size_t sum_block = 2048;  // items per partial sum (a multiple of 256)

// Sets the threads for the following steps (n >= 1; above 1 without OpenMP: ignored).
void set_threads(int n);
int threads();           // threads the loops use now
bool threads_available(); // built with OpenMP
// The default: LSM_THREADS from the environment if set (a number >= 1), else 1.
int default_threads();
// LSM_THREADS as a thread count, 1-4096: 0 when unset or empty, -1 when it is not one.
int threads_from_environment();

inline std::size_t block_count(std::size_t n) { return (n + sum_block - 1) / sum_block; }

// Runs body(k0, k1, b) over the sum blocks [k0, k1) of n items on the threads (b: the block's
// index, where the body leaves any partial sums, to be added in block order after it).
// Loops open an OpenMP region only when it would have more than one thread: a region of one (as
// `#pragma omp parallel if (false)` opens) still makes a futex call at its end and at each barrier
// inside it, a few microseconds each, which a small model pays many times a step. Worksharing
// constructs met outside any region (orphaned) run on the calling thread alone, at no cost.
template <class Body>
void for_blocks(std::size_t n, Body&& body) {
  const std::size_t blocks = block_count(n);
  [[maybe_unused]] const int nt = threads();
  if (nt > 1 && blocks > 1) {
#pragma omp parallel for schedule(static) num_threads(nt)
    for (std::size_t b = 0; b < blocks; ++b) body(b * sum_block, std::min(n, (b + 1) * sum_block), b);
  } else {
    for (std::size_t b = 0; b < blocks; ++b) body(b * sum_block, std::min(n, (b + 1) * sum_block), b);
  }
}

}  // namespace lsm
