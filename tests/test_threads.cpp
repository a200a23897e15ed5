// The thread count does not change results: the same runs on 1 and 2 threads end in the same
// state to the last bit (forces are summed per particle in bond / pair order, energy sums over
// fixed blocks; core/threads.hpp), and `lsm run --threads` writes the same files.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <numbers>

#include "lsm/core/threads.hpp"
#include "lsm/model/build.hpp"
#include "lsm/run/runner.hpp"
#include "lsm/stepper/simulation.hpp"
#include "process_support.hpp"
#include "support.hpp"

namespace lsm {
namespace {

// The state as raw bytes: particles, bonds, pairs with their friction memory, energy accounts.
// A fixed bottom wall under y = 0 and a top wall over y_top, each overlapping the outer particles by
// `overlap`; the top one moves at `top_velocity`.
std::vector<WallSpec> walls_pressing(double y_top, double overlap, std::array<double, 2> top_velocity) {
  WallSpec bottom, top;
  bottom.name = "bottom";
  bottom.point = {0.0, -(0.5 - overlap)};
  bottom.normal = {0.0, 1.0};
  top.name = "top";
  top.point = {0.0, y_top + (0.5 - overlap)};
  top.normal = {0.0, -1.0};
  top.velocity = top_velocity;
  return {bottom, top};
}

void expect_same(const test::Outcome& one, const test::Outcome& two) {
  ASSERT_EQ(one.state.size(), two.state.size());
  EXPECT_EQ(0, std::memcmp(one.state.data(), two.state.data(), one.state.size()))
      << "final state differs between 1 and 2 threads";
  ASSERT_EQ(one.energies.size(), two.energies.size());
  EXPECT_EQ(0, std::memcmp(one.energies.data(), two.energies.data(),
                           one.energies.size() * sizeof(double)))
      << "energy samples differ between 1 and 2 threads";
  EXPECT_EQ(one.broken, two.broken);
  EXPECT_EQ(one.rebuilds, two.rebuilds);
}

// A periodic lattice stretched at once, bonds of Weibull strengths: they break every step with no
// rebuild, so the broken bonds' contacts pile up at the list's end and are merged back into
// particle order (NeighbourList::order_pairs) between force passes.
TEST(Threads, FractureWithPairReorderingIsBitIdenticalOn1And2Threads) {
  ASSERT_TRUE(threads_available()) << "built without OpenMP";
  Config c = test::stretched_breaking_lattice(96, 96);
  c.dt = 0.2;
  const test::Outcome one = test::run_on(c, 1, 80), two = test::run_on(c, 2, 80);
  expect_same(one, two);
  EXPECT_EQ(two.pair_orders, one.pair_orders);
  EXPECT_GT(one.pair_orders, 2);  // the reordering runs, several times
  std::printf("[ figures ] stretched periodic 96x96, 80 steps: %lld bonds broken, %lld rebuilds, %lld pair "
              "reorderings, state %zu bytes equal\n",
              static_cast<long long>(one.broken), static_cast<long long>(one.rebuilds),
              static_cast<long long>(one.pair_orders), one.state.size());
}

TEST(Threads, FractureWithFrictionIsBitIdenticalOn1And2Threads) {
  ASSERT_TRUE(threads_available()) << "built without OpenMP";
  // 96 x 64 periodic lattice (6,144 particles: several sum blocks and neighbour chunks) stretched
  // by 0.6%, Weibull bonds: the weakest break at once, cracks grow, broken pairs touch with friction.
  Config c = test::periodic_lattice(96, 64);
  c.bond_eps_c = 0.01;
  c.bond_weibull_shape = 4.0;
  c.cell_strain = {0.006, 0.0, 0.0};
  c.initial_velocity_rms = 0.02;
  c.viscosity = 0.01;
  c.mu_s = c.mu_d = 0.5;
  c.skin = 0.05;  // rebuilt every few steps
  const test::Outcome one = test::run_on(c, 1, 200), two = test::run_on(c, 2, 200);
  std::printf("[ figures ] fracture 96x64, 200 steps: %lld bonds broken, %lld rebuilds, %lld "
              "contact-kicks, state %zu bytes equal\n",
              static_cast<long long>(one.broken), static_cast<long long>(one.rebuilds),
              static_cast<long long>(one.contact_kicks), one.state.size());
  EXPECT_GT(one.broken, 1000);        // bonds do break (the deferred-force and removal paths run)
  EXPECT_GT(one.rebuilds, 1);         // and the list is rebuilt on threads
  EXPECT_GT(one.contact_kicks, 0);    // the friction solve sees contacts
  expect_same(one, two);
}

TEST(Threads, ShearedFrictionalPackingIsBitIdenticalOn1And2Threads) {
  ASSERT_TRUE(threads_available()) << "built without OpenMP";
  // bench_friction's packing at 48 x 48: 6 contacts per particle, walls, the top one sliding
  // (its first solves start from rest and take hundreds of sweeps, so it stays small).
  Config c;
  const int side = 48;
  const double s = 0.99, row = s * std::numbers::sqrt3 / 2.0;
  for (int b = 0; b < side; ++b)
    for (int i = 0; i < side; ++i)
      c.particles.push_back(ParticleSpec{.x = i * s + ((b % 2) ? 0.5 * s : 0.0), .y = b * row,
                                         .radius = 0.5, .mass = 1.0});
  c.lattice_bonds = false;
  c.boundary_x = Boundary::periodic;
  c.boundary_y = Boundary::free;
  const double y_top = (side - 1) * row, overlap = 0.01 * std::numbers::sqrt3;
  c.box = std::array<double, 4>{-0.25 * s, -1.0, -0.25 * s + side * s, y_top + 1.0};
  c.walls = walls_pressing(y_top, overlap, {1e-3, 0.0});
  c.mu_s = c.mu_d = 0.5;
  c.viscosity = 0.05;
  c.friction_tolerance = 1e-8;
  const test::Outcome one = test::run_on(c, 1, 20), two = test::run_on(c, 2, 20);
  std::printf("[ figures ] sheared packing 48x48, 20 steps: %lld contact-kicks (%.2f per particle "
              "per kick), state %zu bytes equal\n",
              static_cast<long long>(one.contact_kicks),
              static_cast<double>(one.contact_kicks) / (40.0 * side * side), one.state.size());
  EXPECT_GT(one.contact_kicks, 40LL * 2 * side * side);  // at least 2 contacts a particle a kick
  expect_same(one, two);
}

TEST(Threads, ShearedBreakingBlockBetweenFrictionalWallsIsBitIdenticalOn1To3Threads) {
  ASSERT_TRUE(threads_available()) << "built without OpenMP";
  // A bonded 64 x 40 block, periodic in x, squeezed and sheared between two frictional walls
  // (the top one sliding and closing), weak Weibull bonds: bonds break, broken pairs and the
  // walls touch with friction, more than a sum block of contacts, 150 steps. Every part of the
  // friction kick (contact build, solve, memory, heat, work) must give the same bits on 1, 2 and
  // 3 threads (3 does not divide the blocks evenly).
  Config c = test::periodic_lattice(64, 40);
  c.boundary_y = Boundary::free;
  const double y_top = 39 * std::numbers::sqrt3 / 2.0, squeeze = 0.01;
  c.walls = walls_pressing(y_top, squeeze, {0.02, -0.002});
  c.bond_eps_c = 0.008;
  c.bond_weibull_shape = 3.0;
  c.initial_velocity_rms = 0.02;
  c.viscosity = 0.02;
  c.mu_s = 0.6;
  c.mu_d = 0.5;
  c.friction_tolerance = 1e-8;
  const int steps = 150;
  const test::Outcome one = test::run_on(c, 1, steps), two = test::run_on(c, 2, steps),
                      three = test::run_on(c, 3, steps);
  std::printf("[ figures ] sheared breaking block 64x40 between walls, %d steps: %lld bonds broken, "
              "%lld contact-kicks (%zu in the last kick), state %zu bytes equal on 1, 2, 3 threads\n",
              steps, static_cast<long long>(one.broken), static_cast<long long>(one.contact_kicks),
              one.last_contacts, one.state.size());
  EXPECT_GT(one.broken, 200);                   // the bonds break
  EXPECT_GT(one.last_contacts, sum_block);  // more than one sum block of contacts
  expect_same(one, two);
  expect_same(one, three);
}

class ThreadsCli : public test::TempDirTest {};

TEST_F(ThreadsCli, RunWritesTheSameFilesOn1And2Threads) {
  ASSERT_TRUE(threads_available()) << "built without OpenMP";
  // The fracture experiment (plates, Weibull bonds, friction) at 80 x 72, loaded 10x faster.
  const std::string scenario = test::quote(std::string(LSM_SOURCE_DIR) + "/examples/fracture.toml");
  const std::string sets = " --set lattice.nx=80 --set lattice.ny=72 --set time.steps=1500"
                           " --set fracture.strain_rate=4e-4 --set output.snapshot_interval=500";
  for (const char* t : {"1", "2"}) {
    const test::Result r = test::run_lsm(dir(), "run " + scenario + sets + " --out t" + t +
                                                    " --threads " + t);
    ASSERT_EQ(r.code, 0) << r.err;
  }
  int files = 0;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir() / "t1")) {
    if (!e.is_regular_file() || e.path().filename() == "summary.json") continue;  // wall time, threads
    const auto rel = std::filesystem::relative(e.path(), dir() / "t1");
    ASSERT_TRUE(std::filesystem::exists(dir() / "t2" / rel)) << rel;
    EXPECT_TRUE(test::read_text(e.path()) == test::read_text(dir() / "t2" / rel))
        << rel << " differs between --threads 1 and 2";
    ++files;
  }
  const auto broken = test::read_columns(dir() / "t1" / "series.csv", {"broken_bonds"});
  std::printf("[ figures ] fracture 80x72 through lsm run: %d files byte-equal, %.0f bonds broken\n",
              files, broken[0].back());
  EXPECT_GT(broken[0].back(), 0);
  EXPECT_GE(files, 4);
}

}  // namespace
}  // namespace lsm
