#include "lsm/parallel/mpi_reduce.hpp"

#include <cstdint>
#include <stdexcept>
#include <vector>

namespace lsm::parallel {

void allreduce(MPI_Comm comm, std::span<ExactSum> sums) {
  constexpr int n = ExactSum::digits;
  std::vector<std::int64_t> digits(sums.size() * n);
  for (std::size_t s = 0; s < sums.size(); ++s) {
    sums[s].normalise();  // digits below 2^32 in magnitude: 2^31 ranks can add them
    for (int k = 0; k < n; ++k) digits[s * n + k] = sums[s].raw()[k];
  }
  if (MPI_Allreduce(MPI_IN_PLACE, digits.data(), static_cast<int>(digits.size()), MPI_INT64_T,
                    MPI_SUM, comm) != MPI_SUCCESS)
    throw std::runtime_error("global sum: MPI_Allreduce failed");
  for (std::size_t s = 0; s < sums.size(); ++s) {
    for (int k = 0; k < n; ++k) sums[s].raw()[k] = digits[s * n + k];
    sums[s].normalise();
  }
}

double global_sum(MPI_Comm comm, std::span<const double> local_values) {
  ExactSum sum;
  sum.add(local_values);
  allreduce(comm, std::span<ExactSum>(&sum, 1));
  return sum.value();
}

}  // namespace lsm::parallel
