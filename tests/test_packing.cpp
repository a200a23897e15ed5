// The random lattice ([packing]) and imported packings ([import]): solid fraction, coordination
// and overlaps counted here by brute force from the built particles and bonds; the elastic
// experiment on a random packing through `lsm run`; ESyS-Particle geometry and CSV files read back
// exactly, malformed ones refused with their line number.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numbers>
#include <regex>
#include <set>

#include "lsm/core/error.hpp"
#include "lsm/model/build.hpp"
#include "lsm/model/fault.hpp"
#include "lsm/scenario/scenario.hpp"
#include "lsm/stepper/simulation.hpp"
#include "process_support.hpp"

namespace lsm {
namespace {

namespace fs = std::filesystem;
using test::json_number;
using test::quote;
using test::read_text;
using test::run_lsm;
using test::write_text;

struct Counted {
  double solid_fraction, coordination, max_overlap, max_rest_error;
  std::size_t rattlers;  // particles with fewer than 2 bonds
};

// Every pair by brute force (nearest image on periodic axes), independent of the cell grids.
Counted count(const Model& m, double area) {
  const ParticleStore& p = m.particles;
  const std::size_t n = p.n_owned;
  Counted c{};
  double disc_area = 0;
  for (std::size_t k = 0; k < n; ++k) disc_area += std::numbers::pi * p.radius[k] * p.radius[k];
  c.solid_fraction = disc_area / area;
  auto separation = [&](std::size_t i, std::size_t j) {
    double dx = p.x[j] - p.x[i], dy = p.y[j] - p.y[i];
    if (m.box.periodic[0]) dx -= m.box.length[0] * std::round(dx / m.box.length[0]);
    if (m.box.periodic[1]) dy -= m.box.length[1] * std::round(dy / m.box.length[1]);
    return std::hypot(dx, dy);
  };
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j) {
      const double contact = p.radius[i] + p.radius[j];
      c.max_overlap = std::max(c.max_overlap, (contact - separation(i, j)) / contact);
    }
  std::vector<int> bonds(n, 0);
  for (std::size_t b = 0; b < m.bonds.size(); ++b) {
    ++bonds[m.bonds.i[b]];
    ++bonds[m.bonds.j[b]];
    c.max_rest_error = std::max(c.max_rest_error, std::abs(separation(m.bonds.i[b], m.bonds.j[b]) - m.bonds.r0[b]));
  }
  c.coordination = 2.0 * static_cast<double>(m.bonds.size()) / static_cast<double>(n);
  for (int z : bonds) c.rattlers += z < 2;
  return c;
}

TEST(RandomPacking, PeriodicPackingMeetsItsSolidFractionAndCoordination) {
  const Config c = parse_scenario_string(
      "seed = 3\n[packing]\nregion = [0.0, 0.0, 50.0, 40.0]\n"
      "[boundary]\nx = \"periodic\"\ny = \"periodic\"\n");
  const Model m = build_model(c);
  const Counted k = count(m, 50.0 * 40.0);
  std::printf("[ figures ] random packing 50 x 40 periodic: %zu particles, solid fraction %.4f, "
              "coordination %.3f, max overlap %.4f, %zu particles with < 2 bonds, %lld iterations, %.2f s\n",
              m.particles.n_owned, k.solid_fraction, k.coordination, k.max_overlap, k.rattlers,
              static_cast<long long>(m.specimen.relax_iterations), m.specimen.seconds);
  EXPECT_GE(k.solid_fraction, 0.82);
  EXPECT_GE(k.coordination, 5.0);
  EXPECT_LE(k.max_overlap, 0.01 + 1e-12);
  EXPECT_LT(k.max_rest_error, 1e-12);  // every bond rests at its length: no stress at t = 0
  EXPECT_EQ(k.rattlers, 0u);
  EXPECT_NEAR(m.specimen.solid_fraction, k.solid_fraction, 1e-12);
  EXPECT_NEAR(m.specimen.coordination, k.coordination, 1e-12);
  for (std::size_t q = 0; q < m.particles.n_owned; ++q) {
    EXPECT_GE(m.particles.radius[q], 0.4 * 0.95);
    EXPECT_LE(m.particles.radius[q], 0.6);
    EXPECT_NEAR(m.particles.mass[q], 4.0 * m.particles.radius[q] * m.particles.radius[q], 1e-12);
  }
}

TEST(RandomPacking, WalledPackingIsDeterministicFromTheSeed) {
  const std::string text = "[packing]\nregion = [0.0, 0.0, 30.0, 30.0]\nradius = [0.3, 0.7]\n";
  const Model a = build_model(parse_scenario_string("seed = 5\n" + text));
  const Model b = build_model(parse_scenario_string("seed = 5\n" + text));
  const Model other = build_model(parse_scenario_string("seed = 6\n" + text));
  const Counted k = count(a, 30.0 * 30.0);
  std::printf("[ figures ] random packing 30 x 30 walled, radii 0.3-0.7: %zu particles, solid fraction "
              "%.4f, coordination %.3f, max overlap %.4f\n",
              a.particles.n_owned, k.solid_fraction, k.coordination, k.max_overlap);
  EXPECT_GE(k.solid_fraction, 0.82);
  EXPECT_GE(k.coordination, 5.0);
  EXPECT_LE(k.max_overlap, 0.01 + 1e-12);
  ASSERT_EQ(a.particles.n_owned, b.particles.n_owned);
  EXPECT_EQ(a.particles.x, b.particles.x);
  EXPECT_EQ(a.particles.y, b.particles.y);
  EXPECT_EQ(a.bonds.r0, b.bonds.r0);
  EXPECT_NE(a.particles.x, other.particles.x);
  // Walls along free boundaries: every centre inside the region.
  for (std::size_t q = 0; q < a.particles.n_owned; ++q) {
    EXPECT_GT(a.particles.x[q], 0.0);
    EXPECT_LT(a.particles.x[q], 30.0);
  }
}

TEST(RandomPacking, BondGapAloneAndCoordinationTarget) {
  const std::string base = "[packing]\nregion = [0.0, 0.0, 25.0, 25.0]\n";
  const Model gap_only = build_model(parse_scenario_string(base + "coordination = 0.0\nbond_gap = 0.02\n"));
  const Model six = build_model(parse_scenario_string(base + "coordination = 6.0\n"));
  const ParticleStore& p = gap_only.particles;
  double widest = -1;
  for (std::size_t b = 0; b < gap_only.bonds.size(); ++b)
    widest = std::max(widest, gap_only.bonds.r0[b] - p.radius[gap_only.bonds.i[b]] - p.radius[gap_only.bonds.j[b]]);
  EXPECT_LT(widest, 0.02);
  EXPECT_NEAR(2.0 * six.bonds.size() / static_cast<double>(six.particles.n_owned), 6.0, 2.0 / six.particles.n_owned);
}

TEST(RandomPacking, BrokenBondOfAnOverlappingPairTouchesAtItsRestLength) {
  const Model m = build_model(parse_scenario_string("[packing]\nregion = [0.0, 0.0, 20.0, 20.0]\n"));
  // A bond shorter than R_i + R_j (the pair overlaps a little): once broken, the pair's contact
  // distance is its rest length, so the break puts no repulsion energy in (MODEL.md section 1).
  std::size_t pick = m.bonds.size();
  for (std::size_t b = 0; b < m.bonds.size() && pick == m.bonds.size(); ++b)
    if (m.bonds.r0[b] < m.particles.radius[m.bonds.i[b]] + m.particles.radius[m.bonds.j[b]] - 1e-4) pick = b;
  ASSERT_LT(pick, m.bonds.size());
  const GlobalId a = m.particles.gid[m.bonds.i[pick]], b = m.particles.gid[m.bonds.j[pick]];
  const double rest = m.bonds.r0[pick];
  Simulation sim(m, 0.1, 0.3);
  const double before = sim.energy().elastic;  // zero: every bond at rest, no overlap unbonded
  ASSERT_TRUE(sim.break_bond(a, b));
  sim.step(1);
  const ParticleStore& p = sim.model().particles;
  const PairList& pairs = sim.neighbours().pairs();
  bool found = false;
  for (std::size_t q = 0; q < pairs.size(); ++q)
    if (std::minmax<GlobalId>(p.gid[pairs.i[q]], p.gid[pairs.j[q]]) == std::minmax(a, b)) {
      found = true;
      EXPECT_NEAR(pairs.r0[q], rest, 1e-12);
    }
  EXPECT_TRUE(found);
  EXPECT_LT(sim.energy().elastic, before + 1e-12);
}

TEST(RandomPacking, SplitsAtAFault) {
  const Model m = build_model(parse_scenario_string(
      "[packing]\nregion = [0.0, 0.0, 40.0, 24.0]\n[boundary]\nx = \"periodic\"\n"
      "[fault]\nprofile = \"sinusoids\"\n[[fault.mode]]\namplitude = 1.5\nwavelength = 20.0\n"));
  const ParticleStore& p = m.particles;
  std::size_t lower = 0, upper = 0;
  for (std::size_t k = 0; k < p.n_owned; ++k) {
    lower += (p.tags[k] & tag_lower_block) != 0;
    upper += (p.tags[k] & tag_upper_block) != 0;
  }
  EXPECT_GT(lower, p.n_owned / 3);
  EXPECT_GT(upper, p.n_owned / 3);
  for (std::size_t b = 0; b < m.bonds.size(); ++b)
    EXPECT_EQ(p.tags[m.bonds.i[b]] & fault_tags, p.tags[m.bonds.j[b]] & fault_tags);
  EXPECT_TRUE(m.box.periodic[0]);
  EXPECT_DOUBLE_EQ(m.box.length[0], 40.0);
}

TEST(RandomPacking, RefusesTwoSourcesAndABadRadiusRange) {
  EXPECT_THROW(parse_scenario_string("[lattice]\n[packing]\nregion = [0.0, 0.0, 10.0, 10.0]\n"), ScenarioError);
  EXPECT_THROW(parse_scenario_string("[packing]\nregion = [0.0, 0.0, 10.0, 10.0]\nradius = [0.6, 0.4]\n"), ScenarioError);
  EXPECT_THROW(parse_scenario_string("[packing]\nradius = [0.4, 0.6]\n"), ScenarioError);  // no region
  EXPECT_THROW(build_model(parse_scenario_string("[packing]\nregion = [0.0, 0.0, 0.8, 10.0]\n")), InputError);
}

// Too few relaxation iterations leave the discs overlapping so much that meeting packing.overlap
// would shrink them to a few percent of the region: refused, naming the key (it went on unsaid).
TEST(RandomPacking, TooFewIterationsAreRefusedNotShrunkAway) {
  const std::string text = "[packing]\nregion = [0.0, 0.0, 20.0, 20.0]\n";
  try {
    build_model(parse_scenario_string(text, {"packing.max_iterations=1"}));
    ADD_FAILURE() << "one iteration was accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("packing.max_iterations: 1 iterations left the discs overlapping", 0), 0u)
        << e.what();
  }
  EXPECT_NO_THROW(build_model(parse_scenario_string(text)));
}

class PackingRuns : public test::TempDirTest {};

TEST_F(PackingRuns, ElasticExperimentOnARandomPacking) {
  write_text(dir() / "elastic_random.toml",
             "name = \"elastic_random\"\n[experiment]\ntype = \"elastic\"\n"
             "[packing]\nregion = [0.0, 0.0, 40.0, 40.0]\n[viscosity]\nnu = 0.05\n"
             "[time]\ndt = 0.2\nsteps = 3000\n[output]\nenergy_interval = 100\nseries_interval = 20\n");
  const auto r = run_lsm(dir(), "run elastic_random.toml --out out");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("random packing:"), std::string::npos) << r.err;
  const std::string json = read_text(dir() / "out" / "summary.json");
  const double E = json_number(json, "youngs_modulus"), nu = json_number(json, "poisson_ratio");
  const double phi = json_number(json, "solid_fraction"), z = json_number(json, "coordination");
  std::printf("[ figures ] elastic on a random packing 40 x 40 (solid fraction %.4f, coordination %.3f): "
              "E %.5f (regular lattice 1.1547), nu %.5f (regular 1/3)\n", phi, z, E, nu);
  // A random central-force network at coordination 5.5 is softer than the regular lattice
  // (coordination 6) and has a higher Poisson's ratio; the 2D bounds are -1 < nu < 1.
  EXPECT_TRUE(std::isfinite(E) && std::isfinite(nu));
  EXPECT_GT(E, 0.3);
  EXPECT_LT(E, 2.0 / std::sqrt(3.0));
  EXPECT_GT(nu, 1.0 / 3.0);
  EXPECT_LT(nu, 0.7);
  EXPECT_GE(phi, 0.82);
  EXPECT_GE(z, 5.0);
}

const char* small_geo =
    "LSMGeometry 1.2\n"
    "BoundingBox -1 -1 0 5 4 0\n"
    "PeriodicBoundaries 1 0 0\n"
    "Dimension 2D\n"
    "BeginParticles\n"
    "Simple\n"
    "3\n"
    "0.5 0.5 0 0.5 10 1\n"
    "1.5 0.5 0 0.5 20 2\n"
    "1.0 1.366 0 0.5 7 1\n"
    "EndParticles\n"
    "BeginConnect\n"
    "2\n"
    "10 20 0\n"
    "7 20 0\n"
    "EndConnect\n";

TEST_F(PackingRuns, ReadsBackAnEsysGeometryFile) {
  write_text(dir() / "small.geo", small_geo);
  const Config c = parse_scenario_string("[import]\nfile = \"small.geo\"\n[boundary]\nx = \"periodic\"\n", {},
                                         (dir() / "scenario.toml").string());
  EXPECT_EQ(c.imported->format, "esys");
  const Model m = build_model(c);
  const ParticleStore& p = m.particles;
  ASSERT_EQ(p.n_owned, 3u);
  EXPECT_DOUBLE_EQ(p.x[2], 1.0);
  EXPECT_DOUBLE_EQ(p.y[2], 1.366);
  EXPECT_DOUBLE_EQ(p.radius[1], 0.5);
  EXPECT_EQ(p.tags[0], 1u);
  EXPECT_EQ(p.tags[1], 2u);
  ASSERT_EQ(m.bonds.size(), 2u);
  std::set<std::pair<Index, Index>> bonds;
  for (std::size_t b = 0; b < 2; ++b) bonds.insert(std::minmax(m.bonds.i[b], m.bonds.j[b]));
  EXPECT_EQ(bonds, (std::set<std::pair<Index, Index>>{{0, 1}, {1, 2}}));  // ids 10-20 and 7-20
  EXPECT_DOUBLE_EQ(m.box.lo[0], -1.0);
  EXPECT_DOUBLE_EQ(m.box.length[0], 6.0);
  EXPECT_TRUE(m.box.periodic[0]);
  // The file is periodic in x: a scenario that says otherwise is refused.
  EXPECT_THROW(build_model(parse_scenario_string("[import]\nfile = \"small.geo\"\n", {}, (dir() / "s.toml").string())),
               InputError);
}

TEST_F(PackingRuns, RefusesAMalformedEsysFileWithItsLineNumber) {
  std::string bad = small_geo;
  bad.replace(bad.find("1.5 0.5 0 0.5 20 2"), 18, "1.5 0.5 0 0.5 20");  // line 9: a field missing
  write_text(dir() / "bad.geo", bad);
  write_text(dir() / "bad.toml", "[import]\nfile = \"bad.geo\"\n[boundary]\nx = \"periodic\"\n");
  const auto r = run_lsm(dir(), "run bad.toml --out out");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("bad.geo:9:"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  std::string unknown = small_geo;
  unknown.replace(unknown.find("7 20 0"), 6, "7 99 0");  // line 15: no particle 99
  write_text(dir() / "bad.geo", unknown);
  const auto r2 = run_lsm(dir(), "run bad.toml --out out2");
  EXPECT_EQ(r2.code, 2);
  EXPECT_NE(r2.err.find("bad.geo:15:"), std::string::npos) << r2.err;
  std::string short_block = small_geo;
  short_block.replace(short_block.find("\n3\n"), 3, "\n4\n");  // the count says 4: EndParticles too early
  write_text(dir() / "bad.geo", short_block);
  const auto r3 = run_lsm(dir(), "run bad.toml --out out3");
  EXPECT_EQ(r3.code, 2);
  EXPECT_NE(r3.err.find("bad.geo:11:"), std::string::npos) << r3.err;
}

TEST(ImportedPacking, ReadsTheRealEsysFile) {
  // Made by ESyS-Particle 2.3.5 (tests/data/README.md): 472 particles, 658 bonds, radii 0.2-0.5.
  const std::string file = (fs::path(LSM_SOURCE_DIR) / "tests" / "data" / "random_bonded_472.geo").string();
  const Model m = build_model(parse_scenario_string("[import]\nfile = " + quote(file) + "\n"));
  ASSERT_EQ(m.particles.n_owned, 472u);
  EXPECT_EQ(m.bonds.size(), 658u);
  double rmin = 1, rmax = 0, longest_gap = -1;
  std::size_t upper = 0;
  for (std::size_t k = 0; k < 472; ++k) {
    rmin = std::min(rmin, m.particles.radius[k]);
    rmax = std::max(rmax, m.particles.radius[k]);
    upper += m.particles.tags[k] == 1;
  }
  for (std::size_t b = 0; b < m.bonds.size(); ++b)
    longest_gap = std::max(longest_gap, m.bonds.r0[b] - m.particles.radius[m.bonds.i[b]] - m.particles.radius[m.bonds.j[b]]);
  std::printf("[ figures ] ESyS file: 472 particles, %zu bonds, radii %.4f-%.4f, widest bonded gap %.4f, "
              "solid fraction %.4f, coordination %.3f\n", m.bonds.size(), rmin, rmax, longest_gap,
              m.specimen.solid_fraction, m.specimen.coordination);
  EXPECT_GE(rmin, 0.2);
  EXPECT_LE(rmax, 0.5);
  EXPECT_LE(longest_gap, 0.01 + 1e-6);  // its ConnectionFinder bonded pairs within 0.01
  EXPECT_GT(upper, 100u);
  EXPECT_LT(upper, 372u);
}

TEST_F(PackingRuns, ReadsBackACsvFileWithBonds) {
  write_text(dir() / "p.csv",
             "# three discs\nid,x,y,radius,mass,tags\n5,0.0,0.0,0.5,2.0,4\n6,1.0,0.0,0.5,2.0,0\n"
             "9,0.5,0.9,0.45,1.5,0\nbonds\ni,j\n5,6\n9,5\n");
  const Model m = build_model(parse_scenario_string("[import]\nfile = \"p.csv\"\n", {}, (dir() / "s.toml").string()));
  ASSERT_EQ(m.particles.n_owned, 3u);
  EXPECT_DOUBLE_EQ(m.particles.radius[2], 0.45);
  EXPECT_DOUBLE_EQ(m.particles.mass[0], 2.0);
  EXPECT_EQ(m.particles.tags[0], 4u);
  ASSERT_EQ(m.bonds.size(), 2u);
  EXPECT_DOUBLE_EQ(m.bonds.r0[0], 1.0);
  EXPECT_NEAR(m.bonds.r0[1], std::hypot(0.5, 0.9), 1e-15);
  // import.bond_gap adds near pairs: 6-9 has a gap of 1.0296 - 0.95 = 0.0796.
  const Model more = build_model(parse_scenario_string("[import]\nfile = \"p.csv\"\nbond_gap = 0.1\n", {},
                                                       (dir() / "s.toml").string()));
  EXPECT_EQ(more.bonds.size(), 3u);
  write_text(dir() / "q.csv", "x,y,radius\n0,0,0.5\n1,0,0.5\n2,0\n");
  try {
    build_model(parse_scenario_string("[import]\nfile = \"q.csv\"\n", {}, (dir() / "s.toml").string()));
    ADD_FAILURE() << "a short row was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("q.csv:4:"), std::string::npos) << e.what();
  }
  // A byte-order mark before the header (spreadsheets write one) is not part of the first column.
  write_text(dir() / "bom.csv", "\xEF\xBB\xBFx,y,radius\n0,0,0.5\n1,0,0.5\n");
  EXPECT_EQ(build_model(parse_scenario_string("[import]\nfile = \"bom.csv\"\n", {}, (dir() / "s.toml").string()))
                .particles.n_owned, 2u);
  auto refused = [&](const std::string& file, const std::string& what) {
    try {
      build_model(parse_scenario_string("[import]\nfile = \"" + file + "\"\n", {}, (dir() / "s.toml").string()));
      ADD_FAILURE() << file << " was accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  fs::create_directories(dir() / "folder.csv");
  refused("folder.csv", "is a folder, not a file");
  std::string inverted = small_geo;
  inverted.replace(inverted.find("BoundingBox -1 -1 0 5 4 0"), 25, "BoundingBox 0 0 0 -20 9.99 0");
  write_text(dir() / "inverted.geo", inverted);
  refused("inverted.geo", "inverted.geo:2: BoundingBox: the max corner");
}

}  // namespace
}  // namespace lsm
