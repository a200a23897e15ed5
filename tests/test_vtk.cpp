// Particle snapshots (.vtu) and their collection (.pvd), read back by VTK's own XML reader
// (tests/read_vtu.py under /usr/bin/python3, Debian's python3-vtk9) and compared with the engine's
// arrays bit for bit; the per-particle virial stress against the cell average and a hand sum; and
// `lsm run` with output.snapshot_interval.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "lsm/output/vtk.hpp"
#include "lsm/scenario/scenario.hpp"
#include "process_support.hpp"
#include "support.hpp"

namespace lsm {
namespace {

namespace fs = std::filesystem;

using test::quote;
using test::read_text;

// Runs `command`, its stdout into `out`; returns the exit code.
int run(const std::string& command, std::string& out, const fs::path& scratch) {
  const fs::path o = scratch / ".out", e = scratch / ".err";
  const int status = std::system((command + " >" + quote(o.string()) + " 2>" + quote(e.string()) +
                                  " </dev/null").c_str());
  out = read_text(o);
  const std::string err = read_text(e);
  fs::remove(o);
  fs::remove(e);
  const int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  if (code != 0) ADD_FAILURE() << command << " exited " << code << ":\n" << err << out;
  return code;
}

std::string reader(const std::string& mode, const fs::path& file, const fs::path& scratch) {
  const std::string script = std::string(LSM_SOURCE_DIR) + "/tests/read_vtu.py";
  std::string out;
  run("/usr/bin/python3 " + quote(script) + " " + mode + " " + quote(file.string()), out, scratch);
  return out;
}

// One array as VTK read it.
struct Array {
  std::string kind, type;
  int components = 0;
  std::size_t tuples = 0;
  std::vector<std::string> text;  // values as printed: float.hex() or decimal
  std::vector<std::string> component_names;

  std::vector<double> doubles() const {
    std::vector<double> v;
    for (const auto& t : text) v.push_back(std::strtod(t.c_str(), nullptr));
    return v;
  }
  std::vector<long long> integers() const {
    std::vector<long long> v;
    for (const auto& t : text) v.push_back(std::stoll(t));
    return v;
  }
};

std::map<std::string, Array> parse_dump(const std::string& dump) {
  std::map<std::string, Array> arrays;
  std::istringstream in(dump);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::string kind, name;
    ls >> kind >> name;
    if (kind == "components") {
      std::string c;
      while (ls >> c) arrays[name].component_names.push_back(c);
      continue;
    }
    Array& a = arrays[name];
    a.kind = kind;
    ls >> a.type >> a.components >> a.tuples;
    std::string v;
    while (ls >> v) a.text.push_back(v);
  }
  return arrays;
}

bool same_bits(double a, double b) { return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b); }

// Expects `got` (VTK's values, `components` per tuple) to equal the engine's per-particle columns.
void expect_columns(const Array& got, const std::vector<const std::vector<double>*>& columns,
                    std::size_t n, const char* what) {
  ASSERT_EQ(got.type, "double") << what;
  ASSERT_EQ(got.components, static_cast<int>(columns.size())) << what;
  ASSERT_EQ(got.tuples, n) << what;
  const std::vector<double> v = got.doubles();
  ASSERT_EQ(v.size(), n * columns.size()) << what;
  int bad = 0;
  for (std::size_t k = 0; k < n; ++k)
    for (std::size_t c = 0; c < columns.size(); ++c) {
      const double want = columns[c] ? (*columns[c])[k] : 0.0;
      if (!same_bits(v[k * columns.size() + c], want) && bad++ < 5)
        ADD_FAILURE() << what << "[" << k << "][" << c << "]: read " << v[k * columns.size() + c]
                      << ", engine " << want;
    }
  EXPECT_EQ(bad, 0) << what;
}

template <typename T>
void expect_integers(const Array& got, const std::vector<T>& want, std::size_t n,
                     const std::set<std::string>& types, const char* what) {
  EXPECT_TRUE(types.count(got.type)) << what << " read as " << got.type;
  ASSERT_EQ(got.components, 1) << what;
  ASSERT_EQ(got.tuples, n) << what;
  const std::vector<long long> v = got.integers();
  for (std::size_t k = 0; k < n; ++k)
    ASSERT_EQ(v[k], static_cast<long long>(want[k])) << what << "[" << k << "]";
}

using Vtk = test::TempDirTest;

// A 10 x 6 lattice, periodic along x, sheared by its top and bottom rows until bonds break and the
// broken faces slide with friction (so broken_bonds, heat and contacts are all non-zero).
Config sheared_block() {
  Config c;
  c.lattice = LatticeConfig{};
  c.lattice->nx = 10;
  c.lattice->ny = 6;
  c.boundary_x = Boundary::periodic;
  c.bond_eps_c = 0.01;
  c.mu_s = c.mu_d = 0.5;
  c.viscosity = 0.02;
  c.initial_velocity_rms = 0.002;
  const double top = 5 * std::sqrt(3.0) / 2;
  c.plates = {PlateSpec{"bottom", {-1, -0.1, 20, 0.1}, {-0.05, 0}, 0},
                  PlateSpec{"top", {-1, top - 0.1, 20, top + 0.1}, {0.05, 0}, 0}};
  return c;
}

TEST_F(Vtk, SnapshotReadByVtkMatchesTheEngineArraysExactly) {
  Simulation sim = make_simulation(sheared_block());
  double heat = 0;
  for (int n = 0; n < 400; ++n) {
    sim.step();
    heat = 0;
    for (double h : sim.model().particles.heat) heat += h;
    if (sim.broken_bonds() >= 3 && heat > 0 && n > 50) break;
  }
  ASSERT_GE(sim.broken_bonds(), 3) << "the block must break for the test to mean anything";
  ASSERT_GT(heat, 0.0) << "friction must have made heat";
  std::printf("[ figures ] snapshot at step %lld: %lld bonds broken, heat %.3g\n",
              static_cast<long long>(sim.step_count()), static_cast<long long>(sim.broken_bonds()),
              heat);
  Model& m = sim.model();
  ParticleStore& p = m.particles;
  const std::size_t n = p.n_owned;
  // The engine gives every particle grain 0 for now; distinct values show the channel is right,
  // and tag bits above 2^31 that UInt32 is kept.
  for (std::size_t k = 0; k < n; ++k) {
    p.grain[k] = static_cast<std::int32_t>(k % 7) - 2;
    p.tags[k] |= static_cast<std::uint32_t>(k * 2654435761u) & 0xfff00000u;
  }

  const fs::path file = dir() / "snap.vtu";
  const std::size_t lines = write_vtu(file, sim);
  EXPECT_FALSE(fs::exists(dir() / "snap.vtu.tmp"));
  const auto arrays = parse_dump(reader("vtu", file, dir()));
  ASSERT_FALSE(arrays.empty());
  for (const char* name : {"TimeValue", "step", "periodic_bonds_not_drawn", "velocity", "radius",
                           "grain", "tags", "broken_bonds", "stress", "heat", "id", "Points",
                           "connectivity", "offsets", "types"})
    ASSERT_TRUE(arrays.count(name)) << name << " missing from the file";

  // Every column the engine has, to the bit.
  const std::vector<double> zeros(n, 0.0);
  expect_columns(arrays.at("Points"), {&p.x, &p.y, &zeros}, n, "Points");
  expect_columns(arrays.at("velocity"), {&p.vx, &p.vy, &zeros}, n, "velocity");
  expect_columns(arrays.at("radius"), {&p.radius}, n, "radius");
  expect_columns(arrays.at("heat"), {&p.heat}, n, "heat");
  const ParticleStress s = particle_stress(sim);
  expect_columns(arrays.at("stress"), {&s.xx, &s.yy, &s.xy}, n, "stress");
  EXPECT_EQ(arrays.at("stress").component_names, (std::vector<std::string>{"xx", "yy", "xy"}));
  expect_integers(arrays.at("grain"), p.grain, n, {"int"}, "grain");
  expect_integers(arrays.at("tags"), p.tags, n, {"unsigned_int"}, "tags");
  expect_integers(arrays.at("broken_bonds"), p.broken_bonds, n, {"int"}, "broken_bonds");
  expect_integers(arrays.at("id"), p.gid, n, {"int"}, "id");
  long long broken_ends = 0, heat_particles = 0;
  for (std::size_t k = 0; k < n; ++k) {
    broken_ends += p.broken_bonds[k];
    heat_particles += p.heat[k] > 0;
  }
  EXPECT_EQ(broken_ends, 2 * sim.broken_bonds());
  EXPECT_GT(heat_particles, 0);

  // Field data: time and step exact, and the count of periodic bonds left out.
  const auto time = arrays.at("TimeValue").doubles();
  ASSERT_EQ(time.size(), 1u);
  EXPECT_TRUE(same_bits(time[0], sim.time()));
  EXPECT_EQ(arrays.at("step").integers(), std::vector<long long>{sim.step_count()});

  // Cells: a vertex per particle, then a line per intact bond with no periodic image.
  const BondList& b = m.bonds;
  EXPECT_EQ(static_cast<std::int64_t>(b.live()), m.initial_bonds - sim.broken_bonds());
  std::set<std::pair<long long, long long>> want_lines;
  long long periodic = 0;
  for (std::size_t q = 0; q < b.size(); ++q) {
    if (!b.alive(q)) continue;  // broken since the last compaction
    if (b.image_x[q] != 0 || b.image_y[q] != 0) { ++periodic; continue; }
    want_lines.insert(std::minmax<long long>(b.i[q], b.j[q]));
  }
  EXPECT_GT(periodic, 0) << "the periodic lattice must have bonds across x";
  EXPECT_EQ(arrays.at("periodic_bonds_not_drawn").integers(), std::vector<long long>{periodic});
  ASSERT_EQ(lines, want_lines.size());
  const auto conn = arrays.at("connectivity").integers();
  const auto offsets = arrays.at("offsets").integers();
  const auto types = arrays.at("types").integers();
  EXPECT_EQ(arrays.at("types").type, "unsigned_char");
  ASSERT_EQ(types.size(), n + lines);
  ASSERT_EQ(offsets.size(), n + lines + 1);  // VTK keeps a leading 0
  ASSERT_EQ(conn.size(), n + 2 * lines);
  EXPECT_EQ(offsets[0], 0);
  for (std::size_t k = 0; k < n; ++k) {
    EXPECT_EQ(types[k], 1) << "VTK_VERTEX";
    EXPECT_EQ(offsets[k + 1], static_cast<long long>(k + 1));
    EXPECT_EQ(conn[k], static_cast<long long>(k));
  }
  std::set<std::pair<long long, long long>> got_lines;
  for (std::size_t c = 0; c < lines; ++c) {
    EXPECT_EQ(types[n + c], 3) << "VTK_LINE";
    EXPECT_EQ(offsets[n + c + 1], static_cast<long long>(n + 2 * (c + 1)));
    got_lines.insert(std::minmax(conn[n + 2 * c], conn[n + 2 * c + 1]));
  }
  EXPECT_EQ(got_lines, want_lines) << "the lines are exactly the intact, non-periodic bonds";
}

TEST_F(Vtk, EmptyBondListAndSingleParticleAreValidFiles) {
  Config c;
  c.particles = {ParticleSpec{0.5, 0.25, 0.1, -0.2, 0.5, 1, 7}};
  Simulation sim = make_simulation(c);
  const fs::path file = dir() / "one.vtu";
  EXPECT_EQ(write_vtu(file, sim), 0u);
  const auto arrays = parse_dump(reader("vtu", file, dir()));
  ASSERT_TRUE(arrays.count("Points"));
  EXPECT_EQ(arrays.at("Points").doubles(), (std::vector<double>{0.5, 0.25, 0.0}));
  EXPECT_EQ(arrays.at("velocity").doubles(), (std::vector<double>{0.1, -0.2, 0.0}));
  EXPECT_EQ(arrays.at("tags").integers(), std::vector<long long>{7});
  EXPECT_EQ(arrays.at("types").integers(), std::vector<long long>{1});
  EXPECT_EQ(arrays.at("stress").doubles(), (std::vector<double>{0.0, 0.0, 0.0}));
}

TEST(ParticleStress, StretchedPairByHand) {
  // One bond stretched along a 30-degree line and a touching unbonded pair pressed along y:
  // sigma_i = (1/A_i) 1/2 s d (x) d, A_i = 2 sqrt(3) R_i^2.
  Config c;
  const double r = 1.004, a = std::numbers::pi / 6;
  c.particles = {ParticleSpec{0, 0, 0, 0, 0.5, 1, 0},
                 ParticleSpec{std::cos(a), std::sin(a), 0, 0, 0.5, 1, 0},
                 ParticleSpec{0, -0.99, 0, 0, 0.5, 1, 0}};
  c.bonds = {BondSpec{0, 1, 2.0, {}}};
  c.contact_k = 3.0;
  c.overlap_tolerance = 0.1;
  Simulation sim = make_simulation(c);
  const double r0 = sim.model().bonds.r0[0];  // the bond's rest length is its length at the start
  EXPECT_NEAR(r0, 1.0, 1e-15);
  const double dx = r * std::cos(a), dy = r * std::sin(a);
  sim.model().particles.x[1] = dx;  // stretched by 0.4%
  sim.model().particles.y[1] = dy;
  const ParticleStress s = particle_stress(sim);
  const double area = 2 * std::sqrt(3.0) * 0.25;
  const double sb = 2.0 * (r - r0) / r;
  const double sc = 3.0 * (0.99 - 1.0) / 0.99, ey = -0.99;  // compressed: s < 0
  EXPECT_NEAR(s.xx[0], 0.5 * sb * dx * dx / area, 1e-15);
  EXPECT_NEAR(s.yy[0], (0.5 * sb * dy * dy + 0.5 * sc * ey * ey) / area, 1e-15);
  EXPECT_NEAR(s.xy[0], 0.5 * sb * dx * dy / area, 1e-15);
  EXPECT_NEAR(s.xx[1], 0.5 * sb * dx * dx / area, 1e-15);
  EXPECT_GT(s.xx[1], 0) << "a stretched bond is tension, positive";
  EXPECT_NEAR(s.yy[2], 0.5 * sc * ey * ey / area, 1e-15);
  EXPECT_LT(s.yy[2], 0) << "a pressed contact is compression, negative";
  EXPECT_EQ(s.xx[2], 0.0);
}

TEST(ParticleStress, AreaWeightedSumIsTheCellVirial) {
  // A strained periodic lattice with random motion: sum_i A_i sigma_i = A_box virial_stress(false);
  // in the unstrained lattice the particle cells tile the box, so uniform strain gives every
  // particle the cell's stress.
  for (const bool moving : {false, true}) {
    Config c = test::periodic_lattice(8, 6);
    c.cell_strain = {0.003, -0.002, 0};
    if (moving) c.initial_velocity_rms = 0.02;
    Simulation sim = make_simulation(c);
    for (int k = 0; moving && k < 50; ++k) sim.step();
    const ParticleStress s = particle_stress(sim);
    const ParticleStore& p = sim.model().particles;
    const auto cell = sim.virial_stress(false);
    const double box = sim.model().box.length[0] * sim.model().box.length[1];
    double sum[3] = {0, 0, 0};
    for (std::size_t k = 0; k < p.n_owned; ++k) {
      const double A = particle_stress_area(p.radius[k]);
      sum[0] += A * s.xx[k]; sum[1] += A * s.yy[k]; sum[2] += A * s.xy[k];
      if (!moving) {
        EXPECT_NEAR(s.xx[k], s.xx[0], 1e-14);
        EXPECT_NEAR(s.yy[k], s.yy[0], 1e-14);
      }
    }
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(sum[a], box * cell[a], 1e-12 * box * std::abs(cell[0])) << a;
    EXPECT_GT(cell[0], 0) << "stretched along x";
    EXPECT_EQ(particle_stress_area(0.5), std::sqrt(3.0) / 2) << "the lattice's Voronoi cell";
    if (!moving) {
      // Unstrained cells tile the reference box: the particle stress is the cell stress times
      // the box's area change.
      const double area_ratio = box / (8 * 6 * std::sqrt(3.0) / 2);
      EXPECT_NEAR(s.xx[0], cell[0] * area_ratio, 1e-14);
      EXPECT_NEAR(s.yy[0], cell[1] * area_ratio, 1e-14);
    }
  }
}

TEST_F(Vtk, SeriesListsEverySnapshotWithItsTime) {
  Simulation sim = make_simulation(sheared_block());
  SnapshotSeries series(dir());
  std::vector<double> times;
  for (int k = 0; k < 3; ++k) {
    series.write(sim);
    times.push_back(sim.time());
    for (int q = 0; q < 7; ++q) sim.step();
  }
  EXPECT_FALSE(fs::exists(dir() / "particles.pvd.tmp"));
  const std::string listing = reader("pvd", series.pvd_path(), dir());
  std::istringstream in(listing);
  std::string word, stamp, file, time_hex;
  std::size_t points = 0;
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(in >> word >> stamp >> file >> points >> time_hex) << listing;
    EXPECT_EQ(word, "dataset");
    EXPECT_TRUE(same_bits(std::strtod(stamp.c_str(), nullptr), times[k])) << stamp;
    EXPECT_TRUE(same_bits(std::strtod(time_hex.c_str(), nullptr), times[k])) << time_hex;
    EXPECT_EQ(file, "snapshots/particles_" + std::string(9 - std::to_string(7 * k).size(), '0') +
                        std::to_string(7 * k) + ".vtu");
    EXPECT_EQ(points, 60u);
  }
  EXPECT_FALSE(in >> word) << "only three data sets: " << listing;
  EXPECT_GT(times[2], times[1]);

  // A run resumed from its checkpoint at step 7 keeps the entries up to it (times exact; the
  // snapshot at step 7 was written before the checkpoint, and the resumed run goes on from step 8)
  // and removes the files after it.
  const fs::path snaps = dir() / "snapshots";
  std::ofstream(snaps / "notes.txt") << "not a snapshot\n";
  {
    SnapshotSeries resumed(dir(), 7);
    ASSERT_EQ(resumed.entries().size(), 2u);
    EXPECT_EQ(resumed.entries()[0].step, 0);
    EXPECT_TRUE(same_bits(resumed.entries()[0].time, times[0]));
    EXPECT_EQ(resumed.entries()[0].file, "snapshots/particles_000000000.vtu");
    EXPECT_EQ(resumed.entries()[1].step, 7);
    EXPECT_TRUE(same_bits(resumed.entries()[1].time, times[1]));
    EXPECT_TRUE(fs::exists(snaps / "particles_000000000.vtu"));
    EXPECT_TRUE(fs::exists(snaps / "particles_000000007.vtu"));
    EXPECT_FALSE(fs::exists(snaps / "particles_000000014.vtu"));
    resumed.write(sim);  // at step 21
    ASSERT_EQ(resumed.entries().size(), 3u);
    EXPECT_EQ(pvd_text(resumed.entries()), read_text(resumed.pvd_path()));
  }
  // A new run in the same folder (--overwrite) starts afresh, leaving other files alone.
  SnapshotSeries fresh(dir());
  EXPECT_TRUE(fresh.entries().empty());
  EXPECT_FALSE(fs::exists(snaps / "particles_000000000.vtu"));
  EXPECT_FALSE(fs::exists(snaps / "particles_000000021.vtu"));
  EXPECT_TRUE(fs::exists(snaps / "notes.txt"));
}

TEST(SnapshotKey, DefaultsToNoneAndRefusesNegative) {
  EXPECT_EQ(parse_scenario_string("[lattice]\n").snapshot_interval, 0);
  EXPECT_EQ(parse_scenario_string("[lattice]\n[output]\nsnapshot_interval = 25\n").snapshot_interval, 25);
  try {
    parse_scenario_string("[lattice]\n[output]\nsnapshot_interval = -1\n");
    ADD_FAILURE() << "a negative interval must be refused";
  } catch (const ScenarioError& e) {
    EXPECT_EQ(std::string(e.what()), "output.snapshot_interval: must be >= 0, got -1");
  }
}

TEST_F(Vtk, RunWritesSnapshotsAtStepZeroAndEveryInterval) {
  const fs::path scenario = dir() / "snap.toml";
  std::ofstream(scenario) << "[lattice]\nnx = 5\nny = 4\n[initial]\nvelocity_rms = 0.01\n"
                             "[time]\nsteps = 12\ndt = 0.1\n"
                             "[output]\nenergy_interval = 4\nsnapshot_interval = 5\nprogress = 0.0\n";
  const fs::path out = dir() / "out";
  std::string stdout_text;
  ASSERT_EQ(run(quote(LSM_EXE) + " run " + quote(scenario.string()) + " --out " + quote(out.string()),
                stdout_text, dir()),
            0);
  std::set<std::string> files;
  for (const auto& e : fs::directory_iterator(out / "snapshots")) files.insert(e.path().filename());
  EXPECT_EQ(files, (std::set<std::string>{"particles_000000000.vtu", "particles_000000005.vtu",
                                          "particles_000000010.vtu"}));
  const std::string listing = reader("pvd", out / "particles.pvd", dir());
  std::istringstream in(listing);
  std::string word, stamp, file, time_hex;
  std::size_t points = 0;
  const std::pair<int, const char*> expected[] = {{0, "snapshots/particles_000000000.vtu"},
                                                  {5, "snapshots/particles_000000005.vtu"},
                                                  {10, "snapshots/particles_000000010.vtu"}};
  for (const auto& [step, name] : expected) {
    ASSERT_TRUE(in >> word >> stamp >> file >> points >> time_hex) << listing;
    EXPECT_EQ(word, "dataset");
    EXPECT_NEAR(std::strtod(stamp.c_str(), nullptr), 0.1 * step, 1e-12);
    EXPECT_TRUE(same_bits(std::strtod(stamp.c_str(), nullptr), std::strtod(time_hex.c_str(), nullptr)))
        << "the .pvd time is the snapshot's TimeValue";
    EXPECT_EQ(file, name);
    EXPECT_EQ(points, 20u);
  }
  EXPECT_FALSE(in >> word) << listing;
  EXPECT_TRUE(fs::exists(out / "summary.json"));
}

TEST_F(Vtk, RunWithoutIntervalWritesNoSnapshots) {
  const fs::path scenario = dir() / "plain.toml";
  std::ofstream(scenario) << "[lattice]\nnx = 4\nny = 4\n[time]\nsteps = 5\n[output]\nprogress = 0.0\n";
  const fs::path out = dir() / "out";
  std::string stdout_text;
  ASSERT_EQ(run(quote(LSM_EXE) + " run " + quote(scenario.string()) + " --out " + quote(out.string()),
                stdout_text, dir()),
            0);
  EXPECT_FALSE(fs::exists(out / "snapshots"));
  EXPECT_FALSE(fs::exists(out / "particles.pvd"));
}

}  // namespace
}  // namespace lsm
