// The compact state of issue 8: bond stiffness by class, the dense id index, the flat broken-pair
// array, and the bytes per particle of the bonded lattice (at most 200, counted from capacities).
#include <gtest/gtest.h>
#include <malloc.h>

#include <algorithm>
#include <cstdio>
#include <cstring>

#include "lsm/model/build.hpp"
#include "lsm/run/runner.hpp"
#include "lsm/stepper/simulation.hpp"
#include "support.hpp"

namespace lsm {
namespace {

TEST(MemoryLayout, BondStiffnessClassesGiveBackEachBondsK) {
  BondList b;
  const double ks[] = {1.0, 2.5, 1.0, 0.1 + 0.2, 2.5, 0.3};  // 0.1 + 0.2 != 0.3: its own class
  for (int q = 0; q < 6; ++q) b.add(q, q + 1, 0, 0, 1.0, ks[q], 1.1);
  ASSERT_EQ(b.stiffness.size(), 4u);
  for (int q = 0; q < 6; ++q) EXPECT_EQ(b.k(q), ks[q]) << q;
  b.set_k(1, 1.0);
  EXPECT_EQ(b.k(1), 1.0);
  EXPECT_EQ(b.k_class[1], b.k_class[0]);
}

TEST(MemoryLayout, DenseIdIndexFindsEveryIdAndNothingElse) {
  IdIndex ix;
  ix.set(3, 0);
  ix.set(0, 1);
  ix.set(7, 2);
  EXPECT_EQ(ix.size(), 3u);
  EXPECT_EQ(ix.find(3), 0);
  EXPECT_EQ(ix.find(0), 1);
  EXPECT_EQ(ix.at(7), 2);
  EXPECT_EQ(ix.find(1), IdIndex::none);
  EXPECT_EQ(ix.find(-4), IdIndex::none);
  EXPECT_EQ(ix.find(1000), IdIndex::none);
  EXPECT_THROW(ix.at(5), std::out_of_range);
  EXPECT_THROW(ix.set(-1, 0), std::out_of_range);
  const auto pairs = ix.pairs();  // id order, as the checkpoint writes them
  ASSERT_EQ(pairs.size(), 3u);
  EXPECT_EQ(pairs[0], (std::pair<GlobalId, Index>{0, 1}));
  EXPECT_EQ(pairs[2], (std::pair<GlobalId, Index>{7, 2}));
}

TEST(MemoryLayout, BrokenPairsKeepTheFirstR0OfEachPair) {
  BrokenPairs b;
  b.add(pair_key(5, 2), 1.5);
  b.add(pair_key(1, 9), 0.9);
  ASSERT_NE(b.find(pair_key(2, 5)), nullptr);  // found before the merge too
  EXPECT_EQ(*b.find(pair_key(2, 5)), 1.5);
  b.merge();
  b.add(pair_key(0, 4), 1.1);
  b.add(pair_key(2, 5), 7.0);  // noted again: the first r0 stays
  EXPECT_EQ(*b.find(pair_key(4, 0)), 1.1);
  EXPECT_EQ(b.find(pair_key(4, 1)), nullptr);
  EXPECT_EQ(b.size(), 3u);
  EXPECT_EQ(*b.find(pair_key(2, 5)), 1.5);
  const auto& e = b.entries();
  for (std::size_t q = 1; q < e.size(); ++q) EXPECT_LT(e[q - 1].first, e[q].first);
}

// Broken bonds are marked dead in place and compacted later: the dead are skipped, the live keep
// their order, and a swap-removal or a recount after a checkpoint keeps the dead count right.
TEST(MemoryLayout, DeadBondsLeaveTheListInOrderWhenCompacted) {
  BondList b;
  for (int q = 0; q < 8; ++q) b.add(q, q + 1, 0, static_cast<std::int8_t>(q % 2), 1.0 + q, 1.0, 2.0 + q);
  const std::uint64_t ends = b.ends_stamp, stamp = b.stamp;
  b.kill(1);
  b.kill(6);
  EXPECT_NE(b.stamp, stamp);       // a sub-list copied from it (MPI) must be taken again
  EXPECT_EQ(b.ends_stamp, ends);   // the threads' ownership of particles still holds
  EXPECT_EQ(b.size(), 8u);
  EXPECT_EQ(b.live(), 6u);
  EXPECT_FALSE(b.alive(1));
  EXPECT_TRUE(b.alive(2));
  b.recount_dead();
  EXPECT_EQ(b.dead(), 2u);
  b.compact();
  EXPECT_EQ(b.dead(), 0u);
  ASSERT_EQ(b.size(), 6u);
  const Index want[] = {0, 2, 3, 4, 5, 7};
  for (std::size_t q = 0; q < 6; ++q) {
    EXPECT_EQ(b.i[q], want[q]);
    EXPECT_EQ(b.r0[q], 1.0 + want[q]);
    EXPECT_EQ(b.r_cut[q], 2.0 + want[q]);
    EXPECT_EQ(b.image_y[q], want[q] % 2);
  }
  b.kill(5);       // the last slot, dead, swapped into slot 0: still one dead
  b.remove(0);
  EXPECT_EQ(b.dead(), 1u);
  EXPECT_FALSE(b.alive(0));
  b.remove(0);     // removing the dead one itself
  EXPECT_EQ(b.dead(), 0u);
  EXPECT_EQ(b.size(), 4u);
}

// The force pass of a breaking lattice, with the dead left in place, gives the bits of the
// ordered removal after every step (the list compacted after each step, as it was before).
TEST(MemoryLayout, DeadBondsGiveTheBitsOfRemovingEachStepsBreaks) {
  Config c = test::stretched_breaking_lattice(32, 32);
  Simulation lazy = make_simulation(c), each = make_simulation(c);
  std::size_t most_dead = 0;
  for (int n = 1; n <= 60; ++n) {
    lazy.step(n % 20 == 0);
    each.step(n % 20 == 0);
    most_dead = std::max(most_dead, lazy.model().bonds.dead());
    each.model().bonds.compact();
    if (n % 20 == 0) {
      const EnergySample a = lazy.energy(), e = each.energy();
      EXPECT_EQ(std::memcmp(&a.elastic, &e.elastic, sizeof(double)), 0) << n;
      EXPECT_EQ(std::memcmp(&a.kinetic, &e.kinetic, sizeof(double)), 0) << n;
    }
  }
  const ParticleStore &p = lazy.model().particles, &q = each.model().particles;
  auto same = [](const std::vector<double>& a, const std::vector<double>& b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
  };
  EXPECT_TRUE(same(p.x, q.x) && same(p.y, q.y));
  EXPECT_TRUE(same(p.vx, q.vx) && same(p.vy, q.vy));
  EXPECT_TRUE(same(p.fx, q.fx) && same(p.fy, q.fy));
  EXPECT_EQ(lazy.accounts().fracture, each.accounts().fracture);
  EXPECT_EQ(lazy.broken_bonds(), each.broken_bonds());
  EXPECT_EQ(lazy.model().bonds.live(), each.model().bonds.size());
  std::printf("[ figures ] 32 x 32 lattice stretched 0.6%%: %lld bonds broke in 60 steps, at most %zu "
              "dead at once\n", static_cast<long long>(lazy.broken_bonds()), most_dead);
  EXPECT_GT(most_dead, 0u);  // the dead did stay in the list between compactions
  EXPECT_GT(lazy.broken_bonds(), 100);
}

template <class T> std::size_t bytes(const std::vector<T>& v) { return v.capacity() * sizeof(T); }

// Heap in use (glibc: small blocks and mmapped ones).
std::size_t heap_in_use() {
  const struct mallinfo2 mi = mallinfo2();
  return mi.uordblks + mi.hblkhd;
}

TEST(MemoryLayout, BondedLatticeTakesAtMost200BytesPerParticle) {
  Config c = test::periodic_lattice(128, 128);
  c.viscosity = 0.01;
  const std::size_t heap0 = heap_in_use();
  Simulation sim = make_simulation(c);
  for (int s = 0; s < 20; ++s) sim.step(s % 10 == 9);  // (the lists built, energy samples taken)
  const double heap = static_cast<double>(heap_in_use()) - static_cast<double>(heap0);
  const ParticleStore& p = sim.model().particles;
  const BondList& b = sim.model().bonds;
  const std::size_t store = bytes(p.x) + bytes(p.y) + bytes(p.vx) + bytes(p.vy) + bytes(p.fx) +
                            bytes(p.fy) + bytes(p.mass) + bytes(p.radius) +
                            bytes(p.damping) + bytes(p.gid) + bytes(p.grain) + bytes(p.tags) +
                            bytes(p.motion_group) + bytes(p.broken_bonds) + bytes(p.heat) +
                            bytes(p.omega) + bytes(p.theta) + bytes(p.torque) + bytes(p.inertia) +
                            p.index_of.capacity_bytes();
  const std::size_t bonds = bytes(b.i) + bytes(b.j) + bytes(b.image_x) + bytes(b.image_y) +
                            bytes(b.r0) + bytes(b.k_class) + bytes(b.stiffness) + bytes(b.r_cut);
  const double n = static_cast<double>(p.size());
  std::printf("[ figures ] bonded lattice 128 x 128: particle store %.1f, bonds %.1f, total %.1f bytes "
              "per particle; heap in use %.1f\n", store / n, bonds / n, (store + bonds) / n, heap / n);
  EXPECT_EQ(b.size(), 3 * p.size());
  EXPECT_EQ(b.stiffness.size(), 1u);
  EXPECT_TRUE(p.omega.empty());  // no rotation without the DEM
  EXPECT_LE((store + bonds) / n, 200.0);
  // Everything the simulation holds after its first steps: the neighbour list's reference
  // positions and whatever else lives between steps (its builds' working arrays do not).
  EXPECT_LE(heap / n, 200.0);
}

}  // namespace
}  // namespace lsm
