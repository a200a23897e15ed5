// Scenario schema and parser: defaults, every kind of error, overrides, round trip, docs.
#include <gtest/gtest.h>
#include <fmt/format.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>
#include <unistd.h>

#include "lsm/scenario/scenario.hpp"
#include "lsm/scenario/schema.hpp"

namespace {

using lsm::Boundary;
using lsm::Config;
using lsm::ScenarioError;

Config parse(std::string_view text, const std::vector<std::string>& overrides = {}) {
  return lsm::parse_scenario_string(text, overrides, "test.toml");
}

// The message of the ScenarioError that parsing `text` must throw.
std::string error_of(std::string_view text, const std::vector<std::string>& overrides = {}) {
  try {
    parse(text, overrides);
  } catch (const ScenarioError& e) {
    const std::string message = e.what();
    EXPECT_EQ(message.find('\n'), std::string::npos) << "error message must be one line: " << message;
    return message;
  }
  ADD_FAILURE() << "expected a ScenarioError for:\n" << text;
  return {};
}

// Every field except resolved_toml (Config has no operator==; it is a plain contract struct).
void expect_same(const Config& a, const Config& b) {
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.seed, b.seed);
  ASSERT_EQ(a.lattice.has_value(), b.lattice.has_value());
  if (a.lattice) {
    EXPECT_EQ(a.lattice->nx, b.lattice->nx);
    EXPECT_EQ(a.lattice->ny, b.lattice->ny);
    EXPECT_EQ(a.lattice->spacing, b.lattice->spacing);
    EXPECT_EQ(a.lattice->angle_deg, b.lattice->angle_deg);
    EXPECT_EQ(a.lattice->mass, b.lattice->mass);
    EXPECT_EQ(a.lattice->origin, b.lattice->origin);
  }
  ASSERT_EQ(a.particles.size(), b.particles.size());
  for (std::size_t i = 0; i < a.particles.size(); ++i) {
    const auto &p = a.particles[i], &q = b.particles[i];
    EXPECT_EQ(p.x, q.x);
    EXPECT_EQ(p.y, q.y);
    EXPECT_EQ(p.vx, q.vx);
    EXPECT_EQ(p.vy, q.vy);
    EXPECT_EQ(p.radius, q.radius);
    EXPECT_EQ(p.mass, q.mass);
    EXPECT_EQ(p.tags, q.tags);
  }
  ASSERT_EQ(a.bonds.size(), b.bonds.size());
  for (std::size_t i = 0; i < a.bonds.size(); ++i) {
    EXPECT_EQ(a.bonds[i].i, b.bonds[i].i);
    EXPECT_EQ(a.bonds[i].j, b.bonds[i].j);
    EXPECT_EQ(a.bonds[i].k, b.bonds[i].k);
    EXPECT_EQ(a.bonds[i].eps_c, b.bonds[i].eps_c);
  }
  EXPECT_EQ(a.boundary_x, b.boundary_x);
  EXPECT_EQ(a.boundary_y, b.boundary_y);
  EXPECT_EQ(a.box, b.box);
  EXPECT_EQ(a.bond_k, b.bond_k);
  EXPECT_EQ(a.bond_eps_c, b.bond_eps_c);
  EXPECT_EQ(a.lattice_bonds, b.lattice_bonds);
  EXPECT_EQ(a.contact_k, b.contact_k);
  EXPECT_EQ(a.viscosity, b.viscosity);
  EXPECT_EQ(a.gravity, b.gravity);
  EXPECT_EQ(a.dt, b.dt);
  EXPECT_EQ(a.steps, b.steps);
  EXPECT_EQ(a.initial_velocity_rms, b.initial_velocity_rms);
  EXPECT_EQ(a.cell_strain, b.cell_strain);
  EXPECT_EQ(a.cell_strain_rate, b.cell_strain_rate);
  ASSERT_EQ(a.plates.size(), b.plates.size());
  for (std::size_t i = 0; i < a.plates.size(); ++i) {
    EXPECT_EQ(a.plates[i].name, b.plates[i].name);
    EXPECT_EQ(a.plates[i].region, b.plates[i].region);
    EXPECT_EQ(a.plates[i].velocity, b.plates[i].velocity);
    EXPECT_EQ(a.plates[i].ramp_time, b.plates[i].ramp_time);
  }
  EXPECT_EQ(a.skin, b.skin);
  EXPECT_EQ(a.energy_interval, b.energy_interval);
  EXPECT_EQ(a.progress_seconds, b.progress_seconds);
  EXPECT_EQ(a.overlap_tolerance, b.overlap_tolerance);
  EXPECT_EQ(a.runaway_factor, b.runaway_factor);
}

constexpr const char* two_particles = R"(
[[particle]]
x = 0.0
y = 0.0
[[particle]]
x = 1.0
y = 0
)";

// ---- valid scenarios ---------------------------------------------------------------------------

TEST(Scenario, EmptyLatticeGivesTheDefaultsOfConfigHpp) {
  // The schema's defaults and config.hpp's member initialisers must agree.
  Config expected;
  expected.name = "test";
  expected.lattice = lsm::LatticeConfig{};
  const Config parsed = parse("[lattice]\n");
  expect_same(parsed, expected);
  EXPECT_TRUE(std::isinf(parsed.bond_eps_c));
  EXPECT_FALSE(parsed.resolved_toml.empty());
}

TEST(Scenario, ParticleListWithBonds) {
  const Config c = parse(std::string(two_particles) + R"(
[[particle]]
x = 0.5
y = 0.8
radius = 0.4
mass = 2
tags = 5
vx = 0.1
[bond]
k = 2.0
eps_c = 0.05
[[bond.pair]]
i = 0
j = 1
[[bond.pair]]
i = 1
j = 2
k = 3
eps_c = 0.1
)");
  EXPECT_FALSE(c.lattice);
  ASSERT_EQ(c.particles.size(), 3u);
  EXPECT_EQ(c.particles[1].x, 1.0);
  EXPECT_EQ(c.particles[1].radius, 0.5);
  EXPECT_EQ(c.particles[2].mass, 2.0);
  EXPECT_EQ(c.particles[2].tags, 5u);
  EXPECT_EQ(c.particles[2].vx, 0.1);
  EXPECT_EQ(c.bond_k, 2.0);
  EXPECT_EQ(c.bond_eps_c, 0.05);
  ASSERT_EQ(c.bonds.size(), 2u);
  EXPECT_FALSE(c.bonds[0].k);  // inherits bond.k
  EXPECT_FALSE(c.bonds[0].eps_c);
  EXPECT_EQ(c.bonds[1].k, 3.0);
  EXPECT_EQ(c.bonds[1].eps_c, 0.1);
}

TEST(Scenario, IntegerAcceptedForFloat) {
  const Config c = parse("[lattice]\n[time]\ndt = 1\n");
  EXPECT_EQ(c.dt, 1.0);
}

TEST(Scenario, PeriodicBoxAndPrescribedGroups) {
  const Config c = parse(std::string(two_particles) + R"(
[boundary]
x = "periodic"
box = [-1, -1, 3, 2]
[[plate]]
name = "top"
region = [-1, 0.5, 3, 2]
velocity = [0.01, 0]
ramp_time = 10
)");
  EXPECT_EQ(c.boundary_x, Boundary::periodic);
  EXPECT_EQ(c.boundary_y, Boundary::free);
  ASSERT_TRUE(c.box);
  EXPECT_EQ((*c.box)[2], 3.0);
  ASSERT_EQ(c.plates.size(), 1u);
  EXPECT_EQ(c.plates[0].name, "top");
  EXPECT_EQ(c.plates[0].velocity[0], 0.01);
  EXPECT_EQ(c.plates[0].ramp_time, 10.0);
}

TEST(Scenario, LoadsFileAndNamesRunAfterItsStem) {
  const auto path = std::filesystem::temp_directory_path() / "lsm_test_scenario_stem.toml";
  std::ofstream(path) << "[lattice]\nnx = 4\n";
  const Config c = lsm::load_scenario(path.string(), {"lattice.ny=6"});
  std::filesystem::remove(path);
  EXPECT_EQ(c.name, "lsm_test_scenario_stem");
  EXPECT_EQ(c.lattice->nx, 4);
  EXPECT_EQ(c.lattice->ny, 6);
}

// ---- overrides ---------------------------------------------------------------------------------

TEST(Scenario, OverridesSetValues) {
  const Config c = parse("[lattice]\n[time]\ndt = 0.5\n",
                         {"time.dt=0.1", "boundary.x=periodic", "boundary.y = \"periodic\"", "name=run7",
                          "bond.eps_c=0.02", "gravity.g=[0, -0.001]", "bond.lattice=false"});
  EXPECT_EQ(c.dt, 0.1);
  EXPECT_EQ(c.boundary_x, Boundary::periodic);
  EXPECT_EQ(c.boundary_y, Boundary::periodic);
  EXPECT_EQ(c.name, "run7");
  EXPECT_EQ(c.bond_eps_c, 0.02);
  EXPECT_EQ(c.gravity[1], -0.001);
  EXPECT_FALSE(c.lattice_bonds);
}

// An entry of an array of tables is overridden by its index (stage[1].steps), nested ones too.
TEST(Scenario, OverridesSetEntriesOfArraysOfTables) {
  const std::string text =
      "[lattice]\n[[wall]]\nname = \"floor\"\npoint = [0.0, -1.0]\nnormal = [0.0, 1.0]\n[[wall]]\nname = \"roof\"\npoint = [0.0, 40.0]\nnormal = [0.0, -1.0]\n"
      "[[stage]]\nname = \"press\"\nsteps = 100\n[[stage.load]]\nplate = \"roof\"\npressure = 0.001\n[[stage]]\nname = \"hold\"\nsteps = 200\n";
  const Config c = parse(text, {"stage[1].steps=50", "wall[0].velocity=[0.0, 0.002]", "stage[0].load[0].pressure=0.003"});
  ASSERT_EQ(c.stages.size(), 2u);
  EXPECT_EQ(c.stages[0].steps, 100);
  EXPECT_EQ(c.stages[1].steps, 50);
  ASSERT_EQ(c.walls.size(), 2u);
  EXPECT_EQ(c.walls[0].velocity[1], 0.002);
  EXPECT_EQ(c.walls[1].velocity[1], 0.0);
  ASSERT_EQ(c.stages[0].loads.size(), 1u);
  EXPECT_EQ(c.stages[0].loads[0].pressure.value_or(0), 0.003);
  EXPECT_EQ(error_of(text, {"stage[99999999999999999999999].steps=5"}),
            "override 'stage[99999999999999999999999].steps=5': index '99999999999999999999999' of stage is too large");
  EXPECT_EQ(error_of(text, {"stage[2].steps=5"}),
            "override 'stage[2].steps=5': the scenario has 2 [[stage]] entries (numbered from 0)");
  EXPECT_EQ(error_of(text, {"stage[].steps=5"}),
            "override 'stage[].steps=5': 'stage[].steps' is inside an array of tables: name the entry, stage[0].steps");
  EXPECT_EQ(error_of(text, {"stage[0].stepz=5"}),
            "override 'stage[0].stepz=5': unknown key 'stage[0].stepz' (did you mean 'stage[0].steps'?)");
  // validated like the file
  EXPECT_EQ(error_of(text, {"stage[1].steps=-3"}).rfind("stage[1].steps", 0), 0u) << error_of(text, {"stage[1].steps=-3"});
}

// A lattice that 32-bit ids cannot number, or that needs more memory than the machine has, is
// refused in one line before anything is allocated (it died of bad_alloc, or swapped, before).
TEST(Scenario, LatticeTooLargeIsRefusedBeforeItIsMade) {
  EXPECT_EQ(error_of("[lattice]\nnx = 10000000\nny = 10000000\n"),
            "lattice: nx x ny = 10000000 x 10000000: 1e+14 particles, more than the 2,147,483,647 that 32-bit ids name");
  EXPECT_EQ(error_of("[lattice]\nregion = [0.0, 0.0, 1e6, 1e6]\n").rfind("lattice.region: 1.155e+12 particles, more than", 0), 0u);
  // Twice what this machine holds at the lattice's peak, within what 32-bit ids number.
  const double memory = static_cast<double>(::sysconf(_SC_PHYS_PAGES)) * static_cast<double>(::sysconf(_SC_PAGE_SIZE));
  const double side = std::ceil(std::sqrt(2.0 * memory / lsm::lattice_peak_bytes));  // (a cgroup's cap is lower still)
  if (side * side > 2147483647.0) GTEST_SKIP() << "this machine holds more than 2^31 particles' lattice";
  const std::string big = error_of(fmt::format("[lattice]\nnx = {0}\nny = {0}\n", side));
  EXPECT_EQ(big.rfind(fmt::format("lattice: nx x ny = {0} x {0}: {1:.4g} particles need about", side, side * side), 0), 0u) << big;
  // nx and ny are not used with a region: a small region with large nx, ny is made.
  EXPECT_NO_THROW(parse(fmt::format("[lattice]\nnx = {0}\nny = {0}\nregion = [0.0, 0.0, 10.0, 10.0]\n", side)));
  EXPECT_EQ(parse("[lattice]\nnx = 1000\nny = 1000\n").lattice->nx, 1000);
}

TEST(Scenario, PartialUnitsAndAnotherProfilesKeysAreRefused) {
  EXPECT_EQ(error_of("[lattice]\n[units]\nyoungs_modulus = 5e10\n"),
            "units: youngs_modulus, density and grain_size set the scales together; density missing");
  EXPECT_EQ(error_of("[lattice]\n[units]\nyoungs_modulus = 5e10\ndensity = 2700.0\n"),
            "units: youngs_modulus, density and grain_size set the scales together; grain_size missing");
  EXPECT_EQ(error_of("[lattice]\n[fault]\ny0 = 5.0\nprofile = \"sinusoids\"\nrms = 2.0\n"
                     "[[fault.mode]]\namplitude = 1.0\nwavelength = 16.0\n"),
            "fault.rms: used only with fault.profile = \"self-affine\" (this fault's is \"sinusoids\")");
}

TEST(Scenario, UnitsTableTakesPlainNumbers) {
  EXPECT_EQ(error_of("[lattice]\n[units]\nyoungs_modulus = \"50 GPa\"\ndensity = 2700.0\ngrain_size = 1e-3\n"),
            "units.youngs_modulus: '50 GPa': the [units] table takes plain numbers, in Pa");
}

// Keys given where they do nothing are said (a warning: --set cannot remove a key when it
// changes a stage's until to another end).
TEST(Scenario, StageEndKeysOfAnotherEndAreSaidToDoNothing) {
  const std::string two = "[lattice]\n[[plate]]\nname = \"top\"\nregion = [0.0, 10.0, 20.0, 12.0]\n";
  testing::internal::CaptureStderr();
  parse(two + "[[stage]]\nname = \"a\"\nsteps = 10\ndisplacement = 0.5\n");
  EXPECT_EQ(testing::internal::GetCapturedStderr(),
            "lsm: warning: stage[0].displacement is used only with until = \"displacement\" (this stage's is \"steps\"): "
            "it does nothing\n");
  testing::internal::CaptureStderr();
  const Config c = parse(two + "[[stage]]\nname = \"a\"\nsteps = 10\nuntil = \"displacement\"\nplate = \"top\"\n"
                               "displacement = 0.5\n",
                         {"stage[0].until=\"steps\""});
  EXPECT_EQ(testing::internal::GetCapturedStderr(),
            "lsm: warning: stage[0].plate is used only with until = \"displacement\" (this stage's is \"steps\"): it does nothing\n"
            "lsm: warning: stage[0].displacement is used only with until = \"displacement\" (this stage's is \"steps\"): "
            "it does nothing\n");
  EXPECT_EQ(c.stages[0].until, lsm::StageEnd::steps);
}

TEST(Scenario, OverrideErrors) {
  const std::string unknown = error_of("[lattice]\n", {"time.dtt=0.1"});
  EXPECT_NE(unknown.find("unknown key 'time.dtt' (did you mean 'time.dt'?)"), std::string::npos) << unknown;
  EXPECT_NE(error_of("[lattice]\n", {"time.dt"}).find("time.dt"), std::string::npos);
  EXPECT_NE(error_of("[lattice]\n", {"time.dt=fast"}).find("time.dt"), std::string::npos);
  EXPECT_NE(error_of("[lattice]\n", {"particle[].x=1"}).find("particle[].x"), std::string::npos);
  // An override is validated like the file.
  EXPECT_EQ(error_of("[lattice]\n", {"bond.k=-1"}), "bond.k: must be > 0, got -1");
  EXPECT_EQ(error_of("[lattice]\n", {"time.dt=0"}), "time.dt: must be > 0, got 0");
}

// ---- errors ------------------------------------------------------------------------------------

TEST(Scenario, KeyCutShortSuggestsTheKeyItBegins) {
  EXPECT_EQ(error_of("[[plate]]\nname = \"a\"\nregion = [0.0, 0.0, 1.0, 1.0]\nramp = 5.0\n[lattice]\n"),
            "unknown key 'plate[0].ramp' (did you mean 'plate[].ramp_time'?)");
  EXPECT_EQ(error_of("[lattice]\n[time]\nste = 5\n"), "unknown key 'time.ste' (did you mean 'time.steps'?)");
}

TEST(Scenario, UnknownKeysSuggestTheNearest) {
  EXPECT_EQ(error_of("[lattice]\n[time]\ndtt = 0.1\n"), "unknown key 'time.dtt' (did you mean 'time.dt'?)");
  EXPECT_EQ(error_of("[lattice]\n[tme]\ndt = 0.1\n"), "unknown key 'tme' (did you mean 'time'?)");
  EXPECT_EQ(error_of("[[particle]]\nx = 0\ny = 0\nrdius = 1\n"),
            "unknown key 'particle[0].rdius' (did you mean 'particle[].radius'?)");
  EXPECT_EQ(error_of("[lattice]\ncolour = 3\n"), "unknown key 'lattice.colour'");
  // A quoted dotted key is a different key from the dotted path.
  EXPECT_EQ(error_of("\"time.dt\" = 0.1\n[lattice]\n"),
            "unknown key '\"time.dt\"' (a quoted key; write a dotted path without quotes)");
}

TEST(Scenario, WrongTypes) {
  EXPECT_EQ(error_of("[lattice]\nnx = \"big\"\n"), "lattice.nx: expected integer, got string");
  EXPECT_EQ(error_of("[lattice]\nnx = 16.0\n"), "lattice.nx: expected integer, got float");
  EXPECT_EQ(error_of("[lattice]\nspacing = true\n"), "lattice.spacing: expected float, got bool");
  EXPECT_EQ(error_of("[lattice]\n[bond]\nlattice = 1\n"), "bond.lattice: expected bool, got integer");
  EXPECT_EQ(error_of("[lattice]\ntime = 3\n"), "unknown key 'lattice.time'");
  EXPECT_EQ(error_of("time = 3\n[lattice]\n"), "time: expected table, got integer");
  EXPECT_EQ(error_of("[particle]\nx = 0\ny = 0\n"), "particle: expected array of tables ([[particle]]), got table");
  EXPECT_EQ(error_of("[lattice]\n[gravity]\ng = [0, \"down\"]\n"), "gravity.g[1]: expected float, got string");
}

TEST(Scenario, OutOfRangeValues) {
  EXPECT_EQ(error_of("[lattice]\n[bond]\nk = -1\n"), "bond.k: must be > 0, got -1");
  EXPECT_EQ(error_of(std::string(two_particles) + "mass = 0\n"), "particle[1].mass: must be > 0, got 0");
  EXPECT_EQ(error_of("[lattice]\nmass = 0.0\n"), "lattice.mass: must be > 0, got 0");
  EXPECT_EQ(error_of("[lattice]\nnx = 0\n"), "lattice.nx: must be >= 1 and <= 10000000, got 0");
  EXPECT_EQ(error_of("[lattice]\n[time]\ndt = -0.1\n"), "time.dt: must be > 0, got -0.1");
  EXPECT_EQ(error_of("[lattice]\n[time]\nsteps = -1\n"), "time.steps: must be >= 0, got -1");
  EXPECT_EQ(error_of("[lattice]\n[output]\nenergy_interval = 0\n"), "output.energy_interval: must be >= 1, got 0");
  EXPECT_EQ(error_of("[lattice]\n[viscosity]\nnu = -1e-3\n"), "viscosity.nu: must be >= 0, got -0.001");
  EXPECT_EQ(error_of("[lattice]\n[bond]\neps_c = 0\n"), "bond.eps_c: must be > 0, got 0");
  EXPECT_EQ(error_of("[lattice]\n[neighbour]\nskin = 0\n"), "neighbour.skin: must be > 0, got 0");
  EXPECT_EQ(error_of("[lattice]\n[time]\ndt = nan\n"), "time.dt: must be a finite number, got nan");
  EXPECT_EQ(error_of("[lattice]\n[neighbour]\ngrid = [2.5, 1]\n"),
            "neighbour.grid: [2.5, 1] must be two whole numbers >= 1 (or [0, 0]: no grid)");
  EXPECT_EQ(error_of("[lattice]\n[neighbour]\ngrid = [0, 3]\n"),
            "neighbour.grid: [0, 3] must be two whole numbers >= 1 (or [0, 0]: no grid)");
  EXPECT_EQ(error_of("[lattice]\n[neighbour]\ngrid = [512, 512]\n"), "neighbour.grid: [512, 512] has more than 65536 tiles");
  EXPECT_EQ(error_of("[lattice]\n[neighbour]\nsort_order = \"grid\"\n"),
            "neighbour.grid: sort_order = \"grid\" needs the grid [px, py] (one tile a rank: px py ranks)");
}

TEST(Scenario, BadEnumAndArrayLength) {
  EXPECT_EQ(error_of("[lattice]\n[boundary]\nx = \"wrap\"\n"),
            "boundary.x: must be \"free\" or \"periodic\", got \"wrap\"");
  EXPECT_EQ(error_of("[lattice]\n[gravity]\ng = [0, -1, 0]\n"), "gravity.g: expected array of 2 floats, got 3 values");
  EXPECT_EQ(error_of("[lattice]\norigin = 1\n"), "lattice.origin: expected array of 2 floats, got integer");
}

TEST(Scenario, MissingRequiredKey) {
  EXPECT_EQ(error_of("[[particle]]\nx = 0\n"), "particle[0].y: required key missing");
  EXPECT_EQ(error_of(std::string(two_particles) + "[[plate]]\nname = \"a\"\n"),
            "plate[0].region: required key missing");
}

TEST(Scenario, FileErrors) {
  try {
    lsm::load_scenario("/nonexistent/dir/x.toml");
    FAIL() << "expected ScenarioError";
  } catch (const ScenarioError& e) {
    EXPECT_STREQ(e.what(), "scenario file '/nonexistent/dir/x.toml' not found");
  }
  const std::string parse_error = error_of("[lattice]\nnx = = 3\n");
  EXPECT_EQ(parse_error.rfind("test.toml:2:", 0), 0u) << parse_error;
  EXPECT_NE(parse_error.find("TOML parse error"), std::string::npos) << parse_error;
}

TEST(Scenario, CrossFieldChecks) {
  EXPECT_NE(error_of("[lattice]\n" + std::string(two_particles)).find("not both"), std::string::npos);
  EXPECT_NE(error_of("[time]\ndt = 0.1\n").find("no particles"), std::string::npos);
  EXPECT_EQ(error_of(std::string(two_particles) + "[[bond.pair]]\ni = 0\nj = 2\n"),
            "bond.pair[0].j: must index the 2 particles (0 to 1), got 2");
  EXPECT_EQ(error_of(std::string(two_particles) + "[[bond.pair]]\ni = 1\nj = 1\n"),
            "bond.pair[0]: i and j must differ, got 1 and 1");
  EXPECT_EQ(error_of(std::string(two_particles) + "[[bond.pair]]\ni = 0\nj = 1\n[[bond.pair]]\ni = 1\nj = 0\n"),
            "bond.pair[1]: particles 1 and 0 are already bonded");
  EXPECT_NE(error_of("[lattice]\n[[bond.pair]]\ni = 0\nj = 1\n").find("bond.pair"), std::string::npos);
  EXPECT_EQ(error_of(std::string(two_particles) + "[boundary]\ny = \"periodic\"\n"),
            "boundary.box: required when boundary.y is \"periodic\" and there is no [lattice]");
  EXPECT_EQ(error_of(std::string(two_particles) + "[boundary]\nbox = [0, 0, 0, 1]\n"),
            "boundary.box: xmax must be > xmin, got [0, 0, 0, 1]");
  EXPECT_EQ(error_of(std::string(two_particles) + "[boundary]\nbox = [0, 1, 2, 1]\n"),
            "boundary.box: ymax must be > ymin, got [0, 1, 2, 1]");
  EXPECT_EQ(error_of(std::string(two_particles) +
                     "[[plate]]\nname = \"a\"\nregion = [0, 0, 1, 1]\n"
                     "[[plate]]\nname = \"a\"\nregion = [0, 0, 1, 1]\n"),
            "plate[1].name: 'a' is already used by plate[0]");
  // A periodic lattice gives its own box.
  EXPECT_NO_THROW(parse("[lattice]\n[boundary]\nx = \"periodic\"\ny = \"periodic\"\n"));
}

// ---- provenance --------------------------------------------------------------------------------

TEST(Scenario, ResolvedTomlRoundTrips) {
  const std::vector<std::string> scenarios = {
      "[lattice]\nnx = 8\nangle = 30\norigin = [0.25, -1]\n[bond]\neps_c = 0.0123456789012345\n"
      "[boundary]\nx = \"periodic\"\n[[plate]]\nname = \"base\"\nregion = [-1, -1, 9, 0.1]\n",
      std::string(two_particles) +
          "[[particle]]\nx = 0.1\ny = 0.3\nvy = -0.7\ntags = 4294967295\n"
          "[[bond.pair]]\ni = 0\nj = 1\nk = 2.5\n[[bond.pair]]\ni = 2\nj = 1\n"
          "[boundary]\nbox = [-2, -2, 3, 3]\ny = \"periodic\"\n"
          "[cell]\nstrain = [0.001, 0, -1e-9]\nstrain_rate = [0, 1e-6, 0]\n"
          "[gravity]\ng = [0, -0.1]\n[initial]\nvelocity_rms = 0.01\n"
          "[output]\nprogress = 0\n[check]\noverlap = 0.1\n",
  };
  for (const std::string& text : scenarios) {
    const Config first = parse(text, {"seed=42", "time.steps=17", R"(name=run "a\b")"});
    EXPECT_EQ(first.name, R"(run "a\b")");
    const Config second = lsm::parse_scenario_string(first.resolved_toml, {}, "elsewhere.toml");
    expect_same(first, second);
    EXPECT_EQ(first.resolved_toml, second.resolved_toml);
  }
}

TEST(Scenario, ResolvedTomlHasEveryDefault) {
  const Config c = parse("[lattice]\n");
  for (const char* line : {"dt = 0.2", "steps = 1000", "skin = 0.3", "nx = 16", "name = \"test\"", "lattice = true",
                           "x = \"free\"", "energy_interval = 100"})
    EXPECT_NE(c.resolved_toml.find(line), std::string::npos) << line << " missing in:\n" << c.resolved_toml;
  EXPECT_EQ(c.resolved_toml.find("eps_c"), std::string::npos) << "unbreakable bonds are written as no eps_c";
}

// ---- schema ------------------------------------------------------------------------------------

TEST(Schema, EveryKeyIsDocumentedOnce) {
  std::set<std::string> paths;
  for (const lsm::KeyDef& key : lsm::scenario_schema()) {
    EXPECT_TRUE(paths.insert(key.path).second) << key.path << " declared twice";
    EXPECT_FALSE(key.doc.empty()) << key.path;
    EXPECT_FALSE(key.unit.empty()) << key.path;
    EXPECT_EQ(lsm::find_key(key.path), &key);
  }
  EXPECT_EQ(lsm::find_key("time.dtt"), nullptr);
}

TEST(Schema, MarkdownMatchesCommittedDocs) {
  const std::filesystem::path doc_path = std::filesystem::path(LSM_SOURCE_DIR) / "docs" / "scenario.md";
  const std::string generated = lsm::schema_markdown();
  if (std::getenv("LSM_REGENERATE_DOCS")) std::ofstream(doc_path, std::ios::binary) << generated;
  std::ifstream in(doc_path, std::ios::binary);
  ASSERT_TRUE(in) << doc_path << " is missing";
  std::stringstream committed;
  committed << in.rdbuf();
  EXPECT_EQ(committed.str(), generated)
      << doc_path << " is stale: run `LSM_REGENERATE_DOCS=1 lsm_tests --gtest_filter=Schema.*` "
      << "(or `lsm keys > docs/scenario.md`) and commit it";
}

}  // namespace
