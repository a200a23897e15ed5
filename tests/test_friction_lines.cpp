// Line solves of the friction solve: a held chain is solved exactly in a few sweeps, where scalar
// Gauss-Seidel needs of the order of length^2 / pi^2 sweeps to spread a force along it.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "lsm/friction/friction_solve.hpp"

namespace lsm {
namespace {

// A row of n particles of equal mass touching along x (tangents along y), closed into a ring
// (periodic row) or open, every contact held before the kick with a bound far above the need.
// Free vertical velocities vary along the row; held, the row moves as one body, so every end
// velocity is the row's mean (momentum), and nothing changes along x.
struct Row {
  FrictionContacts c;
  std::vector<double> vx, vy, mob;
  double mean = 0;
};

Row held_row(int n, bool ring) {
  Row r;
  r.vx.assign(n, 0.0);
  r.mob.assign(n, 0.05);
  for (int p = 0; p < n; ++p) {
    r.vy.push_back(1e-3 * std::sin(2 * M_PI * p / n) + 3e-4 * std::cos(6 * M_PI * p / n + 1) + 1e-4);
    r.mean += r.vy.back() / n;
  }
  for (int p = 0; p + (ring ? 0 : 1) < n; ++p)
    r.c.add(p, (p + 1) % n, 0.0, 1.0, 1.0, 100.0, 100.0, 0.0, 0, 0.0, 0.0);
  return r;
}

FrictionStats solve(Row& r, bool lines) {
  FrictionParams p;
  p.tolerance = 1e-13;
  p.max_sweeps = 200000;
  p.polish_max = 0;  // the sweeps (and lines) alone
  p.line_solves = lines;
  return friction_solve(r.c, r.vx.data(), r.vy.data(), r.mob.data(), 0.1, p);
}

TEST(FrictionLines, HeldRowMovesAsOneBodyAfterAFewSweepsWithLineSolves) {
  for (const bool ring : {true, false}) {
    const int n = 128;
    Row with = held_row(n, ring), without = held_row(n, ring);
    const FrictionStats a = solve(with, true), b = solve(without, false);
    double worst_line = 0, worst_plain = 0;
    for (int p = 0; p < n; ++p) {
      worst_line = std::max(worst_line, std::abs(with.vy[p] - with.mean));
      worst_plain = std::max(worst_plain, std::abs(without.vy[p] - without.mean));
      EXPECT_EQ(with.vx[p], 0.0);
    }
    std::printf("[ figures ] held %s of %d: with line solves %d sweeps, |v - mean| %.2e; scalar "
                "Gauss-Seidel %d sweeps, %.2e\n",
                ring ? "ring" : "open row", n, a.sweeps, worst_line, b.sweeps, worst_plain);
    EXPECT_TRUE(a.converged);
    EXPECT_LE(worst_line, 1e-12);
    for (std::size_t k = 0; k < with.c.size(); ++k) EXPECT_EQ(with.c.state[k], ContactState::stick);
    EXPECT_LE(a.sweeps, 5);
    EXPECT_GT(b.sweeps, 100 * a.sweeps);  // what the lines are for
  }
}

}  // namespace
}  // namespace lsm
