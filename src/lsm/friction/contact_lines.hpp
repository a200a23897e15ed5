#pragma once
// Lines of contacts for the friction solve's line (block) Gauss-Seidel: chains of contacts that
// continue each other straight through a shared particle, like the rows of a packed crystal.
// Along such a chain the held contacts are coupled as a tridiagonal system (each particle shared
// by two consecutive contacts), whose slow modes (the chain's force rearranging along its whole
// length) scalar Gauss-Seidel needs of the order of length^2 sweeps for; solved exactly it takes one.
#include <cstdint>
#include <vector>

#include "lsm/core/particles.hpp"

namespace lsm {

struct ContactLines {
  // Line L holds contacts order[start[L]] ... order[start[L + 1] - 1], consecutive ones sharing
  // the particle through[q] (for a closed line the last entry is the particle that the last and
  // the first share; for an open one it is unused). Only topology: the couplings are taken from
  // the tangents when used.
  std::vector<std::int32_t> start, order, through;
  std::vector<std::uint8_t> closed;  // the line is a ring (periodic row)
  std::vector<std::int32_t> line_of;  // per contact: its line, -1 for none
  std::size_t longest = 0;
  // Groups of lines that share no particle, so that a group's lines can be solved at once: group
  // g holds lines group_lines[group_start[g] .. group_start[g + 1]); groups from parallel_groups
  // on may share particles (solved in order on one thread).
  std::vector<std::int32_t> group_start, group_lines;
  std::size_t parallel_groups = 0;

  std::size_t count() const { return closed.size(); }
  std::size_t groups() const { return group_start.empty() ? 0 : group_start.size() - 1; }

  // From the contacts (particle ends i, j, i = -1 for a wall, which joins no line; tangents tx,
  // ty). Contacts continue each other through particle p when each is the other's straightest
  // continuation there and their directions from p are opposite within 'straight' (cosine); lines
  // shorter than min_length are left out.
  void build(std::size_t n, const Index* i, const Index* j, const double* tx, const double* ty,
             double straight = 0.95, std::size_t min_length = 3);

 private:
  // The links and the contacts' ends (i, j) of the last build, whose lines stand while they do;
  // the tangents the continuations were decided on, and per particle how far they may turn
  // before one could change (build).
  std::vector<std::int32_t> last_link;
  std::vector<std::uint64_t> last_ends;
  std::vector<double> decided_tx, decided_ty, margin, turned;
  double last_straight = 0;
  std::size_t last_min_length = 0;
  bool built = false;
  void make_groups(std::size_t particles, const Index* i, const Index* j);
};

}  // namespace lsm
