// The cell-grid Verlet list against a brute-force search over every pair, periodic or not.
#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>
#include <set>

#include "lsm/neighbour/neighbour_list.hpp"
#include "support.hpp"

namespace lsm {
namespace {

using PairSet = std::set<std::pair<GlobalId, GlobalId>>;

PairSet brute_force(const ParticleStore& p, const Box& box, const BondList& bonds, double range) {
  std::set<std::pair<Index, Index>> bonded;
  for (std::size_t b = 0; b < bonds.size(); ++b)
    bonded.insert({std::min(bonds.i[b], bonds.j[b]), std::max(bonds.i[b], bonds.j[b])});
  PairSet out;
  for (std::size_t i = 0; i < p.size(); ++i)
    for (std::size_t j = i + 1; j < p.size(); ++j) {
      double dx = p.x[j] - p.x[i], dy = p.y[j] - p.y[i];
      if (box.periodic[0]) dx -= box.length[0] * std::nearbyint(dx / box.length[0]);
      if (box.periodic[1]) dy -= box.length[1] * std::nearbyint(dy / box.length[1]);
      if (dx * dx + dy * dy < range * range &&
          !bonded.count({static_cast<Index>(i), static_cast<Index>(j)}))
        out.insert({p.gid[i], p.gid[j]});
    }
  return out;
}

PairSet listed(const ParticleStore& p, const PairList& l) {
  PairSet out;
  for (std::size_t q = 0; q < l.size(); ++q) {
    const auto a = p.gid[l.i[q]], b = p.gid[l.j[q]];
    const bool fresh = out.insert({std::min(a, b), std::max(a, b)}).second;
    EXPECT_TRUE(fresh) << "pair listed twice";
  }
  return out;
}

// Separations through the stored images must be the true nearest-image separations.
void expect_images_exact(const ParticleStore& p, const Box& box, const PairList& l) {
  for (std::size_t q = 0; q < l.size(); ++q) {
    const double dx = p.x[l.j[q]] - p.x[l.i[q]] + l.image_x[q] * box.length[0];
    const double dy = p.y[l.j[q]] - p.y[l.i[q]] + l.image_y[q] * box.length[1];
    ASSERT_LE(std::abs(dx), 0.5 * box.length[0] + 1e-9);
    ASSERT_LE(std::abs(dy), 0.5 * box.length[1] + 1e-9);
  }
}

void check_case(bool px, bool py) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> ux(0, 20), uy(0, 12), step(-1, 1);
  ParticleStore p;
  for (int k = 0; k < 500; ++k) p.add_owned(k, ux(rng), uy(rng), 0, 0, 1, 0.5);
  Box box;
  box.lo = {0, 0};
  box.length = {20, 12};
  box.periodic = {px, py};
  BondList bonds;
  for (Index k = 0; k + 1 < 500; k += 7) bonds.add(k, k + 1, 0, 0, 1, 1, 2);
  NeighbourList nl(0.3);
  nl.build(p, box, bonds, {});
  EXPECT_EQ(listed(p, nl.pairs()), brute_force(p, box, bonds, nl.cutoff()));
  expect_images_exact(p, box, nl.pairs());

  // Moves of less than half the skin: every pair now in contact is already listed.
  for (std::size_t k = 0; k < p.size(); ++k) { p.x[k] += 0.1 * step(rng); p.y[k] += 0.1 * step(rng); }
  const PairSet in_list = listed(p, nl.pairs());
  for (const auto& pr : brute_force(p, box, bonds, 1.0)) EXPECT_TRUE(in_list.count(pr));
  EXPECT_LT(nl.max_displacement_since_build(p), 0.5 * nl.skin());

  // Large moves (particles cross the periodic edges), then a rebuild: exact again.
  for (std::size_t k = 0; k < p.size(); ++k) { p.x[k] += 3 * step(rng); p.y[k] += 3 * step(rng); }
  nl.build(p, box, bonds, {});
  EXPECT_EQ(listed(p, nl.pairs()), brute_force(p, box, bonds, nl.cutoff()));
  expect_images_exact(p, box, nl.pairs());
}

// The reference positions are floats from the particles' lowest corner: the displacement check
// is never below the true displacement and, 3 x 10^6 r0 from the origin, hardly above it.
TEST(NeighbourSearch, DisplacementCheckBoundsTheMotionFarFromTheOrigin) {
  for (const double origin : {0.0, 3.0e6}) {
    ParticleStore p;
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> u(0.0, 40.0);
    for (int k = 0; k < 400; ++k) p.add_owned(k, origin + u(rng), origin + u(rng), 0, 0, 1, 0.5);
    Box box;
    BondList bonds;
    NeighbourList nl(0.3);
    nl.build(p, box, bonds, {});
    const double still = nl.max_displacement_since_build(p);
    EXPECT_GE(still, 0.0);
    EXPECT_LT(still, 1e-5) << origin;  // (the rounding bound alone: 40 r0 across)
    for (const double d : {1e-9, 1e-4, 0.1}) {
      const double x7 = p.x[7];
      p.x[7] = x7 + d;
      EXPECT_GE(nl.max_displacement_since_build(p), d) << origin << " " << d;
      EXPECT_LT(nl.max_displacement_since_build(p), d + 1e-5) << origin << " " << d;
      p.x[7] = x7;
    }
  }
}

TEST(NeighbourSearch, MatchesBruteForceFreeBoundaries) { check_case(false, false); }
TEST(NeighbourSearch, MatchesBruteForcePeriodicX) { check_case(true, false); }
TEST(NeighbourSearch, MatchesBruteForcePeriodicXY) { check_case(true, true); }

TEST(NeighbourSearch, SmallPeriodicBoxWithTwoCellsFindsEachPairOnce) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0, 2.7);
  ParticleStore p;
  for (int k = 0; k < 12; ++k) p.add_owned(k, u(rng), u(rng), 0, 0, 1, 0.5);
  Box box;
  box.lo = {0, 0};
  box.length = {2.7, 2.7};
  box.periodic = {true, true};
  NeighbourList nl(0.3);
  BondList none;
  nl.build(p, box, none, {});
  EXPECT_EQ(listed(p, nl.pairs()), brute_force(p, box, none, nl.cutoff()));
}

}  // namespace
}  // namespace lsm

namespace lsm {
namespace {

TEST(NeighbourSearch, ListStaysCompleteDuringARunAndRebuildsOnlyWhenNeeded) {
  // An unbonded lattice "gas" with fast random motion: contacts form and open all the time.
  Config c;
  c.lattice = LatticeConfig{};
  c.lattice->nx = 20;
  c.lattice->ny = 20;
  c.lattice->spacing = 1.05;  // not touching at the start
  c.boundary_x = c.boundary_y = Boundary::periodic;
  c.lattice_bonds = false;
  c.initial_velocity_rms = 0.1;
  c.dt = 0.1;
  Simulation sim = make_simulation(c);
  BondList none;
  double fastest_path = 0;  // distance the fastest particle of each step could have covered
  for (int n = 1; n <= 3000; ++n) {
    double v2 = 0;
    const auto& q = sim.model().particles;
    for (std::size_t k = 0; k < q.size(); ++k) v2 = std::max(v2, q.vx[k] * q.vx[k] + q.vy[k] * q.vy[k]);
    fastest_path += c.dt * std::sqrt(v2);
    sim.step();
    if (n % 10) continue;
    const auto& p = sim.model().particles;
    const PairSet in_list = listed(p, sim.neighbours().pairs());
    for (const auto& pr : brute_force(p, sim.model().box, none, 1.0))
      ASSERT_TRUE(in_list.count(pr)) << "contact missing from the list at step " << n;
  }
  // A rebuild needs some particle to have moved half the skin since the last one, so their number
  // is bounded by the fastest particles' path over half the skin (10% margin: v at half steps).
  const double bound = 1.1 * fastest_path / (0.5 * sim.neighbours().skin()) + 1;
  std::printf("[ figures ] %ld neighbour rebuilds in 3000 steps (bound from the fastest path %.0f)\n",
              static_cast<long>(sim.neighbours().builds()), bound);
  EXPECT_GT(sim.neighbours().builds(), 5);
  EXPECT_LE(sim.neighbours().builds(), bound);
}


// order_pairs: an ordered prefix (as a rebuild lists pairs) and a tail of runs appended later
// (broken bonds' contacts, step by step) become the stable sort of the whole list by first
// particle, each pair's values and memory moved with it; a tail up to an eighth stays put.
TEST(NeighbourSearch, PairsOutOfOrderAreMergedBackOnceTheyAreAnEighth) {
  NeighbourList nl;
  PairList& pl = nl.pairs();
  std::mt19937 rng(7);
  for (Index i = 0; i < 2000; ++i) pl.add(i, i + 1, 0, 0, 1.0 + 1e-6 * i);
  auto append_runs = [&](int runs, int per_run) {
    for (int r = 0; r < runs; ++r) {
      std::vector<Index> firsts(per_run);
      for (auto& f : firsts) f = static_cast<Index>(rng() % 2000);
      std::sort(firsts.begin(), firsts.end());  // one step's breaks: in bond order
      for (const Index f : firsts) pl.add(f, f + 7, 1, -1, 0.5);
    }
  };
  for (std::size_t q = 0; q < pl.size(); ++q) pl.friction[q] = static_cast<double>(q);  // tags
  EXPECT_FALSE(nl.order_pairs());  // in order already
  append_runs(2, 100);             // 200 of 2200: more than 256 needed
  for (std::size_t q = 0; q < pl.size(); ++q) pl.friction[q] = static_cast<double>(q);
  EXPECT_FALSE(nl.order_pairs());
  EXPECT_EQ(pl.friction[2100], 2100.0);  // untouched
  append_runs(3, 60);              // 380 of 2380 out of order: more than an eighth
  const std::size_t n = pl.size();
  for (std::size_t q = 0; q < n; ++q) {
    pl.friction[q] = static_cast<double>(q);
    pl.prior[q] = static_cast<std::int8_t>(q % 3 - 1);
  }
  const PairList before = pl;
  std::vector<std::size_t> expect(n);
  std::iota(expect.begin(), expect.end(), 0);
  std::stable_sort(expect.begin(), expect.end(), [&](std::size_t a, std::size_t b) { return before.i[a] < before.i[b]; });
  ASSERT_TRUE(nl.order_pairs());
  ASSERT_EQ(pl.size(), n);
  for (std::size_t q = 0; q < n; ++q) {
    const std::size_t from = expect[q];
    ASSERT_EQ(pl.friction[q], static_cast<double>(from)) << "slot " << q;
    EXPECT_EQ(pl.i[q], before.i[from]);
    EXPECT_EQ(pl.j[q], before.j[from]);
    EXPECT_EQ(pl.image_x[q], before.image_x[from]);
    EXPECT_EQ(pl.image_y[q], before.image_y[from]);
    EXPECT_EQ(pl.r0[q], before.r0[from]);
    EXPECT_EQ(pl.prior[q], before.prior[from]);
  }
  EXPECT_NE(pl.stamp, before.stamp);  // the threads' partition is redone
  EXPECT_EQ(nl.pair_orders(), 1);
  EXPECT_FALSE(nl.order_pairs());
}

}  // namespace
}  // namespace lsm
