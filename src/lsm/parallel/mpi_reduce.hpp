#pragma once
// Global sums over MPI ranks that give the same bits on any rank count (issue 9, "same answers").
// Scheme: each rank adds its values into an ExactSum (no rounding), the ranks add the accumulators'
// integer digits with MPI_Allreduce (integer addition is associative, so the reduction tree does
// not matter), and the total is rounded once. Chosen over gathering (global id, value) pairs and
// summing in global-id order because it sends 68 integers per sum instead of every value, needs no
// sort, and is also independent of the OpenMP partition: the serial stepper can use the same
// accumulator and match to the bit. Its result is the correctly rounded sum, not the plain
// index-order sum of a serial run, so serial sums that must match go through ExactSum too.
#include <mpi.h>

#include <span>

#include "lsm/parallel/exact_sum.hpp"

namespace lsm::parallel {

// Sums every rank's accumulators in place, elementwise (one MPI_Allreduce for all of them).
void allreduce(MPI_Comm comm, std::span<ExactSum> sums);

// The correctly rounded sum of all ranks' values, identical on every rank and for any rank count.
double global_sum(MPI_Comm comm, std::span<const double> local_values);

}  // namespace lsm::parallel
