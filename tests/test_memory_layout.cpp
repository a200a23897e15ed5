// The compact state of issue 8: bond stiffness by class, the dense id index, the flat broken-pair
// array, and the bytes per particle of the bonded lattice (at most 200, counted from capacities).
#include <gtest/gtest.h>

#include <cstdio>

#include "lsm/model/build.hpp"
#include "lsm/run/runner.hpp"
#include "lsm/stepper/simulation.hpp"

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

template <class T> std::size_t bytes(const std::vector<T>& v) { return v.capacity() * sizeof(T); }

TEST(MemoryLayout, BondedLatticeTakesAtMost200BytesPerParticle) {
  Config c;
  c.lattice = LatticeConfig{};
  c.lattice->nx = c.lattice->ny = 64;
  c.boundary_x = c.boundary_y = Boundary::periodic;
  c.viscosity = 0.01;
  const Simulation sim = make_simulation(c);
  const ParticleStore& p = sim.model().particles;
  const BondList& b = sim.model().bonds;
  const std::size_t store = bytes(p.x) + bytes(p.y) + bytes(p.vx) + bytes(p.vy) + bytes(p.fx) +
                            bytes(p.fy) + bytes(p.mass) + bytes(p.inv_mass) + bytes(p.radius) +
                            bytes(p.damping) + bytes(p.gid) + bytes(p.grain) + bytes(p.tags) +
                            bytes(p.motion_group) + bytes(p.broken_bonds) + bytes(p.heat) +
                            bytes(p.omega) + bytes(p.theta) + bytes(p.torque) + bytes(p.inertia) +
                            p.index_of.capacity_bytes();
  const std::size_t bonds = bytes(b.i) + bytes(b.j) + bytes(b.image_x) + bytes(b.image_y) +
                            bytes(b.r0) + bytes(b.k_class) + bytes(b.stiffness) + bytes(b.r_cut);
  const double n = static_cast<double>(p.size());
  std::printf("[ figures ] bonded lattice 64 x 64: particle store %.1f, bonds %.1f, total %.1f bytes "
              "per particle\n", store / n, bonds / n, (store + bonds) / n);
  EXPECT_EQ(b.size(), 3 * p.size());
  EXPECT_EQ(b.stiffness.size(), 1u);
  EXPECT_TRUE(p.omega.empty());  // no rotation without the DEM
  EXPECT_LE((store + bonds) / n, 200.0);
}

}  // namespace
}  // namespace lsm
