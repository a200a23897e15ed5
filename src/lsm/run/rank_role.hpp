#pragma once
// This process's part in an MPI run (src/cli/main.cpp fills it in under mpirun; the default is a
// serial run). Every rank runs the whole run loop on the whole model; `distribute` splits the
// simulation's force pass over the ranks (parallel/mpi_step.hpp). Only rank 0 writes the run
// folder: the others write their identical files into a scratch folder (output/scratch.hpp).
#include <functional>

namespace lsm {

class Simulation;

struct RankRole {
  int rank = 0, ranks = 1;
  std::function<void(Simulation&)> distribute;
  std::function<void()> barrier;
  std::function<int(int)> max_over_ranks;  // a collective: the largest of every rank's value
};

}  // namespace lsm
