// Run under mpirun with 1, 2 and 4 ranks: the global sum of 1e5 values of widely different
// magnitudes, spread over the ranks by the domain decomposition, must have the same bits on every
// rank count: here, the bits of the exact sum of all values in global-id order on one process.
#include <mpi.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>
#include <vector>

#include "lsm/parallel/decomposition.hpp"
#include "lsm/parallel/mpi_reduce.hpp"

using namespace lsm;
using namespace lsm::parallel;

int main(int argc, char** argv) {
  MPI_Init(&argc, &argv);
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);

  // Every rank draws the same particles (global id = draw order) and keeps those it owns.
  constexpr int n = 100000;
  Box box;
  box.lo = {0, 0};
  box.length = {160, 40};
  box.periodic = {true, false};
  const Decomposition dec(box, size, 1.3);
  std::mt19937_64 rng(2026);
  std::uniform_real_distribution<double> ux(0, 160), uy(0, 40), mant(0.5, 1), ex(-30, 30);
  std::vector<double> all(n), mine, mine_sq;
  ExactSum reference, reference_sq;
  for (int k = 0; k < n; ++k) {
    const double x = ux(rng), y = uy(rng);
    const double v = (rng() & 1 ? 1 : -1) * mant(rng) * std::pow(10.0, ex(rng));
    all[k] = v;
    reference.add(v);
    reference_sq.add(v * v);
    if (dec.owner(x, y) == rank) mine.push_back(v), mine_sq.push_back(v * v);
  }

  int failures = 0;
  long long owned = static_cast<long long>(mine.size()), total = 0;
  MPI_Allreduce(&owned, &total, 1, MPI_LONG_LONG, MPI_SUM, MPI_COMM_WORLD);
  if (total != n) {
    if (rank == 0) std::printf("FAIL: ranks own %lld particles, not %d\n", total, n);
    ++failures;
  }

  const double sum = global_sum(MPI_COMM_WORLD, mine);
  ExactSum pair[2];
  pair[0].add(mine);
  pair[1].add(mine_sq);
  allreduce(MPI_COMM_WORLD, pair);
  // The plain way, for contrast: rank-order partial sums combined by MPI's double MPI_SUM.
  double naive_local = 0, naive = 0;
  for (double v : mine) naive_local += v;
  MPI_Allreduce(&naive_local, &naive, 1, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
  double in_order = 0;
  for (double v : all) in_order += v;

  // Every rank must hold the same bits.
  const auto bits = std::bit_cast<std::uint64_t>(sum);
  std::uint64_t bits_min = 0, bits_max = 0;
  MPI_Allreduce(&bits, &bits_min, 1, MPI_UINT64_T, MPI_MIN, MPI_COMM_WORLD);
  MPI_Allreduce(&bits, &bits_max, 1, MPI_UINT64_T, MPI_MAX, MPI_COMM_WORLD);

  if (rank == 0) {
    const auto ref_bits = std::bit_cast<std::uint64_t>(reference.value());
    std::printf("[ figures ] %d ranks (grid %d x %d), rank 0 owns %zu of %d values in 1e-30..1e30\n",
                size, dec.shape().px, dec.shape().py, mine.size(), n);
    std::printf("[ figures ] exact global sum %.17g (bits %016llx), serial exact %016llx\n", sum,
                static_cast<unsigned long long>(bits), static_cast<unsigned long long>(ref_bits));
    std::printf("[ figures ] plain double sums: global-id order %.17g, per-rank + MPI_SUM %.17g\n",
                in_order, naive);
    if (bits != ref_bits) std::printf("FAIL: global sum differs from the serial exact sum\n"), ++failures;
    if (bits_min != bits_max) std::printf("FAIL: ranks disagree on the sum\n"), ++failures;
    if (std::bit_cast<std::uint64_t>(pair[0].value()) != ref_bits ||
        std::bit_cast<std::uint64_t>(pair[1].value()) !=
            std::bit_cast<std::uint64_t>(reference_sq.value()))
      std::printf("FAIL: allreduce of two accumulators differs from the serial sums\n"), ++failures;
    // The values cancel to many orders below the largest: the test would catch a rounded scheme.
    if (!(std::abs(sum - in_order) > 0))
      std::printf("note: the plain sum happens to equal the exact sum\n");
  }
  MPI_Bcast(&failures, 1, MPI_INT, 0, MPI_COMM_WORLD);
  MPI_Finalize();
  return failures ? 1 : 0;
}
