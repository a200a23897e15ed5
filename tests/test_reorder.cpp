// Particles renumbered along the Hilbert curve (model/reorder.hpp, neighbour.sort): the curve's
// ranges are the box's halves and quadrants, a renumbered model steps as the original does (by
// global id, to rounding), a sorted run gives the same bits on any thread count, and the automatic
// rule sorts a scattered order once and a row order never.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <string>
#include <tuple>
#include <vector>

#include "lsm/core/error.hpp"
#include "lsm/model/build.hpp"
#include "lsm/model/reorder.hpp"
#include "lsm/output/checkpoint.hpp"
#include "lsm/scenario/scenario.hpp"
#include "process_support.hpp"
#include "support.hpp"

namespace lsm {
namespace {

std::vector<Index> shuffled(std::size_t n, unsigned seed) {
  std::vector<Index> order(n);
  std::iota(order.begin(), order.end(), Index{0});
  std::mt19937_64 g(seed);
  std::shuffle(order.begin(), order.end(), g);
  return order;
}

// The MPI friction scenario: a bonded block breaking under a plate at constant pressure that
// shears it over a frictional moving wall, with gravity, damping and the adaptive step.
Config friction_shear(const std::string& sort, const std::string& file = "friction_shear.toml") {
  return load_scenario(std::string(LSM_SOURCE_DIR) + "/tests/mpi/" + file, {"neighbour.sort=\"" + sort + "\""});
}

TEST(Reorder, HilbertRangesAreTheBoxsQuadrants) {
  Model m = build_model(test::periodic_lattice(128, 148));  // 128 x 128.2: 2^7 cells a side
  const ParticleStore& p = m.particles;
  const double spread_rows = order_spread(p, m.box, m.typical_spacing);
  renumber(m, hilbert_order(p, m.box, m.typical_spacing));
  // The curve visits the quadrants (left-bottom, left-top, right-top, right-bottom) one after the other.
  const double hx = m.box.lo[0] + 0.5 * m.box.length[0], hy = m.box.lo[1] + 0.5 * m.box.length[1];
  int last = 0, skipped = 0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    const double x = m.box.wrap(0, p.x[k]), y = m.box.wrap(1, p.y[k]);
    if (std::abs(x - hx) < 1e-6 || std::abs(y - hy) < 1e-6) { ++skipped; continue; }  // (on a cell edge)
    const int quadrant = x < hx ? (y < hy ? 0 : 1) : (y < hy ? 3 : 2);
    ASSERT_GE(quadrant, last) << "particle " << k << " at (" << x << ", " << y << ")";
    last = quadrant;
  }
  EXPECT_EQ(last, 3);  // all four seen
  EXPECT_LT(skipped, 300);
  const double spread_curve = order_spread(p, m.box, m.typical_spacing);
  renumber(m, shuffled(p.size(), 7));
  const double spread_random = order_spread(p, m.box, m.typical_spacing);
  EXPECT_LT(spread_rows, 1.2);
  EXPECT_LT(spread_curve, 2.0);
  EXPECT_GT(spread_random, 0.9 * static_cast<double>(block_count(p.size())));  // every block spans the box
}

// Renumbering changes only the order of sums (forces over bonds and pairs, the solver's sweeps):
// particles found by id follow the original numbering's to rounding over a short window, both for
// a model renumbered before it starts and for a run that renumbers at every rebuild (the pairs'
// and walls' friction memory carried through, the plate's members and the contacts renamed).
void expect_alike_by_id(const Simulation& sa, const Simulation& sb, std::int64_t min_broken = 100) {
  const ParticleStore& pa = sa.model().particles;
  const ParticleStore& pb = sb.model().particles;
  double dx = 0, dv = 0, dq = 0;
  for (std::size_t k = 0; k < pa.size(); ++k) {
    const Index q = pb.index_of.at(pa.gid[k]);
    dx = std::max({dx, std::abs(pa.x[k] - pb.x[q]), std::abs(pa.y[k] - pb.y[q])});
    dv = std::max({dv, std::abs(pa.vx[k] - pb.vx[q]), std::abs(pa.vy[k] - pb.vy[q])});
    dq = std::max(dq, std::abs(pa.heat[k] - pb.heat[q]));
    if (!pa.omega.empty()) dv = std::max(dv, std::abs(pa.omega[k] - pb.omega[q]));  // (the DEM's spin)
  }
  EXPECT_LT(dx, 1e-10);
  EXPECT_LT(dv, 1e-10);
  EXPECT_LT(dq, 1e-10);
  EXPECT_GE(sa.broken_bonds(), min_broken);
  EXPECT_EQ(sa.broken_bonds(), sb.broken_bonds());
  EXPECT_GT(sa.accounts().heat, 0.0);
  EXPECT_NEAR(sb.accounts().heat, sa.accounts().heat, 1e-10 * sa.accounts().heat);
  EXPECT_NEAR(sb.accounts().work, sa.accounts().work, 1e-10 * std::abs(sa.accounts().work));
  EXPECT_NEAR(sb.accounts().fracture, sa.accounts().fracture, 1e-10 * sa.accounts().fracture);
  // (a contact whose slip memory were lost would start again instead of slipping on)
  for (int k = 0; k < contact_state_count; ++k)
    EXPECT_EQ(sa.friction_totals().counts[k], sb.friction_totals().counts[k]) << contact_state_names[k];
  if (sa.model().plates.empty()) return;
  const auto pl = sa.driver_state("top"), pw = sb.driver_state("top");
  EXPECT_NEAR(pl.position[1], pw.position[1], 1e-10);
  EXPECT_NEAR(pl.force[0], pw.force[0], 1e-9);
  const auto wl = sa.driver_state("bottom"), ww = sb.driver_state("bottom");
  EXPECT_NEAR(wl.force[0], ww.force[0], 1e-9);
  EXPECT_NEAR(wl.force[1], ww.force[1], 1e-9);
}

TEST(Reorder, RenumberedModelStepsAlikeByGlobalId) {
  const Config c = friction_shear("never");
  Model a = build_model(c);
  Model b = build_model(c);
  renumber(b, shuffled(b.particles.size(), 11));
  Simulation sa(std::move(a), step_params(c)), sb(std::move(b), step_params(c));
  for (int n = 0; n < 60; ++n) {
    sa.step();
    sb.step();
  }
  expect_alike_by_id(sa, sb);
}

// Two runs of c stepped alike; after `before` steps the second is renumbered at random, then both
// go on `after` steps. `at_renumbering` looks at the first run then.
template <class Look>
void renumber_midway(const Config& c, int before, int after, unsigned seed, std::int64_t min_broken,
                     Look&& at_renumbering) {
  Simulation sa = make_simulation(c), sb = make_simulation(c);
  auto step_both = [&](int steps) {
    for (int n = 0; n < steps; ++n) {
      sa.step();
      sb.step();
    }
  };
  step_both(before);
  at_renumbering(sa);
  sb.renumber_particles(shuffled(sb.model().particles.size(), seed));
  step_both(after);
  EXPECT_EQ(sb.particle_sorts(), 1);
  expect_alike_by_id(sa, sb, min_broken);
}

// Mid-run, with every contact's slip memory at stake (the wall's 128 contacts slip): the pairs'
// and the wall's memory follow their particles' new numbers through the rebuild.
TEST(Reorder, RunRenumberedMidwayStepsAlikeByGlobalId) {
  renumber_midway(friction_shear("never"), 30, 40, 5, 100, [](const Simulation&) {});
}

// The DEM's bonds keep their orientation (their state is oriented i -> j) and move with their
// shear and bending state; its contacts' shear springs ride on the pairs' memory.
TEST(Reorder, DemRunRenumberedMidwayStepsAlikeByGlobalId) {
  renumber_midway(friction_shear("never", "dem_shear.toml"), 100, 60, 9, 10, [](const Simulation&) {});
}

// Later in the shear run many broken pairs slip (hundreds at step 150): their slip memory (its
// direction, the sign of u = (v_j - v_i) . t) is the same whichever end a renumbering puts first.
TEST(Reorder, SlippingPairsRenumberedStepAlikeByGlobalId) {
  renumber_midway(friction_shear("never"), 150, 30, 13, 100, [](const Simulation& s) {
    std::int64_t slipping = 0;
    for (const auto v : s.neighbours().pairs().prior) slipping += v != 0;
    EXPECT_GT(slipping, 200);
  });
}

// Both orders: rows of cells (here columns: the box is wider than high) and the Hilbert curve.
TEST(Reorder, RunSortedAtEveryRebuildStepsAlikeByGlobalId) {
  for (const char* order : {"rows", "hilbert"}) {
    Config c = friction_shear("always");
    c.sort_order = order;
    Simulation sa = make_simulation(friction_shear("never"));
    Simulation sb = make_simulation(c);
    for (int n = 0; n < 60; ++n) {
      sa.step();
      sb.step();
    }
    EXPECT_GE(sb.particle_sorts(), 2) << order;
    expect_alike_by_id(sa, sb);
  }
}

TEST(Reorder, SortedRunsAreTheSameOnAnyThreadCount) {
  for (const char* order : {"rows", "hilbert"}) {
    Config c = friction_shear("always");
    c.sort_order = order;
    std::string state[2];
    std::int64_t sorts[2];
    for (int t = 1; t <= 2; ++t) {
      set_threads(t);
      Simulation sim = make_simulation(c);
      for (int n = 0; n < 150; ++n) sim.step(n % 50 == 49);
      set_threads(1);
      state[t - 1] = test::state_bytes(sim);
      sorts[t - 1] = sim.particle_sorts();
    }
    EXPECT_GE(sorts[0], 3) << order;
    EXPECT_EQ(sorts[0], sorts[1]) << order;
    EXPECT_TRUE(state[0] == state[1]) << order;
  }
}

// Rows of cells along the shorter side: a shuffled lattice 128 wide and 64 rows high comes back
// in columns, each column's cells bottom to top.
TEST(Reorder, RowsOrderRunsAlongTheShorterSide) {
  Model m = build_model(test::periodic_lattice(128, 64));
  const ParticleStore& p = m.particles;
  renumber(m, shuffled(p.size(), 4));
  renumber(m, spatial_order(p, m.box, m.typical_spacing, SortOrder::rows));
  const double w = m.box.length[0] / std::floor(m.box.length[0] / m.typical_spacing);
  const double h = m.box.length[1] / std::floor(m.box.length[1] / m.typical_spacing);
  auto cell = [&](std::size_t k, int a) {
    return static_cast<int>(std::floor((m.box.wrap(a, a == 0 ? p.x[k] : p.y[k]) - m.box.lo[a]) / (a == 0 ? w : h)));
  };
  for (std::size_t k = 1; k < p.size(); ++k) {
    const std::pair<int, int> before{cell(k - 1, 0), cell(k - 1, 1)}, here{cell(k, 0), cell(k, 1)};
    ASSERT_LE(before, here) << "particle " << k;
  }
  EXPECT_LT(order_spread(p, m.box, m.typical_spacing), 1.3);
}

// neighbour.sort_order = "grid": the tiles of a 3 x 2 grid one after the other (tile iy px + ix, each
// a third of the cells across and half of them up), rows along x within each, so that 6 ranks
// owning equal ranges own the grid's sub-domains.
TEST(Reorder, GridOrderListsTheTilesOneAfterTheOther) {
  Model m = build_model(test::periodic_lattice(96, 112));  // 96 x 97.0: 96 x 97 cells
  const ParticleStore& p = m.particles;
  renumber(m, shuffled(p.size(), 5));
  renumber(m, spatial_order(p, m.box, m.typical_spacing, SortOrder::grid, {3, 2}));
  const double w = m.box.length[0] / std::floor(m.box.length[0] / m.typical_spacing);
  const double h = m.box.length[1] / std::floor(m.box.length[1] / m.typical_spacing);
  const int cx = static_cast<int>(std::floor(m.box.length[0] / m.typical_spacing));
  const int cy = static_cast<int>(std::floor(m.box.length[1] / m.typical_spacing));
  auto cell = [&](std::size_t k, int a) {
    const double q = (m.box.wrap(a, a == 0 ? p.x[k] : p.y[k]) - m.box.lo[a]) / (a == 0 ? w : h);
    return std::clamp(static_cast<int>(std::floor(q)), 0, (a == 0 ? cx : cy) - 1);
  };
  std::vector<std::size_t> per_tile(6, 0);
  std::tuple<int, int, int> last{-1, -1, -1};
  for (std::size_t k = 0; k < p.size(); ++k) {
    const int x = cell(k, 0), y = cell(k, 1);
    const int tile = (y * 2 / cy) * 3 + x * 3 / cx;
    const std::tuple<int, int, int> here{tile, y, x};
    ASSERT_LE(last, here) << "particle " << k;
    last = here;
    ++per_tile[static_cast<std::size_t>(tile)];
  }
  // Equal shares of the cells: the tiles' counts differ by a row or a column of particles.
  for (const std::size_t c : per_tile) EXPECT_NEAR(static_cast<double>(c), p.size() / 6.0, 120.0);
  EXPECT_THROW(spatial_order(p, m.box, m.typical_spacing, SortOrder::grid, {0, 2}), std::invalid_argument);
  // Asked for, the model starts in the grid's order (the grid given: an order chosen for the rank
  // count would not be the serial run's).
  Config c = friction_shear("auto");
  c.sort_order = "grid";
  c.sort_grid = {2, 2};
  const Simulation given = make_simulation(c);
  EXPECT_EQ(given.particle_sorts(), 1);
  const Model& g = given.model();
  const std::vector<Index> square = spatial_order(g.particles, g.box, g.typical_spacing, SortOrder::grid, {2, 2});
  for (std::size_t k = 0; k < square.size(); ++k) ASSERT_EQ(square[k], static_cast<Index>(k));
}

// A scattered order (an imported file's, a mixed gouge's) is sorted at the first rebuild, here the
// one a simulation starts with; the sorted order then stays (a sort of it changes nothing); a row
// order is never sorted; `never` keeps the scattered order.
TEST(Reorder, AutomaticRuleSortsAScatteredOrderOnce) {
  Config c = friction_shear("auto");
  Model m = build_model(c);
  const double threshold = sort_threshold(block_count(m.particles.size()));
  EXPECT_LT(order_spread(m.particles, m.box, m.typical_spacing), threshold);
  Simulation rows(Model(m), step_params(c));
  EXPECT_EQ(rows.particle_sorts(), 0);
  renumber(m, shuffled(m.particles.size(), 3));
  EXPECT_GT(order_spread(m.particles, m.box, m.typical_spacing), threshold);
  Simulation sorted(Model(m), step_params(c));
  EXPECT_EQ(sorted.particle_sorts(), 1);
  const Model& s = sorted.model();
  EXPECT_LT(order_spread(s.particles, s.box, s.typical_spacing), 2.0);
  for (int n = 0; n < 100; ++n) sorted.step();
  EXPECT_EQ(sorted.particle_sorts(), 1);
  EXPECT_GT(sorted.neighbours().builds(), 5);
  // The bonds follow their particles, sorted by their ends, i < j.
  const BondList& b = s.bonds;
  for (std::size_t q = 0; q < b.size(); ++q) {
    ASSERT_LT(b.i[q], b.j[q]);
    if (q > 0) ASSERT_LE(b.i[q - 1], b.i[q]);
  }
  Config never = c;
  never.sort = "never";
  Simulation kept(Model(m), step_params(never));
  EXPECT_EQ(kept.particle_sorts(), 0);
  EXPECT_GT(order_spread(kept.model().particles, kept.model().box, kept.model().typical_spacing), threshold);
}

// Asked for the curve (neighbour.sort_order = "hilbert"), the automatic rule starts the model
// along it, as the ranks' compact patches; in rows it keeps the builder's rows.
TEST(Reorder, AutomaticRuleStartsAlongTheCurveWhenAskedFor) {
  Config c = friction_shear("auto");
  c.sort_order = "hilbert";
  Simulation sim = make_simulation(c);
  EXPECT_EQ(sim.particle_sorts(), 1);
  const Model& m = sim.model();
  const std::vector<Index> order = hilbert_order(m.particles, m.box, m.typical_spacing);
  for (std::size_t k = 0; k < order.size(); ++k) ASSERT_EQ(order[k], static_cast<Index>(k));
  for (int n = 0; n < 100; ++n) sim.step();
  EXPECT_EQ(sim.particle_sorts(), 1);  // (the curve's order has not scattered)
  c.sort_order = "rows";
  EXPECT_EQ(make_simulation(c).particle_sorts(), 0);
}

// The rule is part of the saved state: a run resumed from a checkpoint renumbers where the
// uninterrupted one does, and ends in its bits.
TEST(Reorder, SortingRunResumedFromACheckpointGoesOnBitForBit) {
  const Config c = friction_shear("always");
  Simulation whole = make_simulation(c);
  for (int n = 0; n < 240; ++n) whole.step();
  Simulation first = make_simulation(c);
  for (int n = 0; n < 120; ++n) first.step();
  first.complete_pair_memory();  // (the serial kicks keep it in the contacts)
  Checkpoint ck = decode_checkpoint(encode_checkpoint(c.resolved_toml, first, RunProgress{}), "memory");
  Simulation resumed = std::move(*ck.sim);
  for (int n = 0; n < 120; ++n) resumed.step();
  EXPECT_GT(resumed.particle_sorts(), 3);
  EXPECT_EQ(first.particle_sorts() + resumed.particle_sorts(), whole.particle_sorts());
  EXPECT_TRUE(test::state_bytes(whole) == test::state_bytes(resumed));
}

// A script's own order stands: the refresh after renumber_particles does not sort it again.
TEST(Reorder, RenumberKeepsTheCallersOrderUnderEveryRule) {
  for (const char* rule : {"auto", "always"}) {
    Simulation sim = make_simulation(friction_shear(rule));
    sim.step();
    const std::vector<std::int32_t> before = sim.model().particles.gid;
    const std::vector<Index> order = shuffled(before.size(), 21);
    const std::int64_t sorts = sim.particle_sorts();
    sim.renumber_particles(order);
    const ParticleStore& p = sim.model().particles;
    for (std::size_t k = 0; k < p.size(); ++k) ASSERT_EQ(p.gid[k], before[static_cast<std::size_t>(order[k])]) << rule;
    EXPECT_EQ(sim.particle_sorts(), sorts + 1) << rule;
    EXPECT_THROW(sim.renumber_particles(std::vector<Index>(p.size(), 0)), InputError);
  }
}

class ReorderCli : public test::TempDirTest {};

// The gouge example's grains sorted at every rebuild, resumed from its last checkpoint (step
// 4,000 of 4,401): grains.csv, measured against the model built again from the scenario, is the
// uninterrupted run's to the last digit (each grain's members summed in id order).
TEST_F(ReorderCli, SortedGrainsResumeToTheSameGrainsCsv) {
  const std::string run = "run " + test::quote(std::string(LSM_SOURCE_DIR) + "/examples/gouge.toml") +
                          " --set 'neighbour.sort=\"always\"' --set output.checkpoint_interval=2000 --out ";
  ASSERT_EQ(test::run_lsm(dir(), run + "full").code, 0);
  ASSERT_EQ(test::run_lsm(dir(), run + "part").code, 0);
  const test::Result r = test::run_lsm(dir(), "resume part");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_GT(test::json_number(test::read_text(dir() / "part" / "summary.json"), "particle_sorts"), 0);
  for (const char* file : {"grains.csv", "energy.csv"}) EXPECT_TRUE(test::same_file(dir() / "part" / file, dir() / "full" / file));
}

}  // namespace
}  // namespace lsm
