// Physical units (MODEL.md section 1, plane strain): a lattice set from a rock's Young's modulus,
// density and grain size carries waves at the continuum speeds sqrt(1.2 E/rho), sqrt(0.4 E/rho).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <unistd.h>

#include "lsm/scenario/scenario.hpp"
#include "support.hpp"

namespace lsm {
namespace {

// Granite-like rock: E = 50 GPa, rho = 2700 kg/m^3, 1 mm grains.
constexpr double E = 50e9, rho = 2700.0, grain = 1e-3;

std::string rock_scenario(const std::string& body) {
  return "[units]\nyoungs_modulus = 50e9\ndensity = 2700.0\ngrain_size = 1e-3\n" + body;
}

TEST(Units, ScalesFollowThePlaneStrainMapping) {
  const Config c = parse_scenario_string(rock_scenario("[lattice]\n"));
  const double b = grain;  // thickness defaults to the grain size
  EXPECT_TRUE(c.units.physical);
  EXPECT_DOUBLE_EQ(c.units.stiffness, 8.0 * std::sqrt(3.0) / 15.0 * E * b);
  EXPECT_DOUBLE_EQ(c.units.mass, std::sqrt(3.0) / 2.0 * rho * grain * grain * b);
  EXPECT_DOUBLE_EQ(c.units.time, std::sqrt(c.units.mass / c.units.stiffness));
  EXPECT_DOUBLE_EQ(c.units.length, grain);
}

TEST(Units, ValuesWrittenWithUnitsAreConvertedOnce) {
  const Config c = parse_scenario_string(rock_scenario(
      "[lattice]\nspacing = \"1 mm\"\n[time]\ndt = \"0.02 us\"\n"
      "[[plate]]\nname = \"top\"\nregion = [\"-1 mm\", \"10 mm\", \"20 mm\", \"12 mm\"]\n"
      "velocity = [\"0.5 m/s\", 0.0]\n"));
  EXPECT_DOUBLE_EQ(c.lattice->spacing, 1.0);
  EXPECT_NEAR(c.dt, 0.02e-6 / c.units.time, 1e-15);
  EXPECT_NEAR(c.plates[0].region[1], 10.0, 1e-12);
  EXPECT_NEAR(c.plates[0].velocity[0], 0.5 / (c.units.length / c.units.time), 1e-15);
  EXPECT_EQ(c.plates[0].velocity[1], 0.0);
}

TEST(Units, WrongOrMissingUnitsAreRefusedNamingTheKey) {
  auto message = [](const std::string& text) {
    try {
      parse_scenario_string(text);
    } catch (const ScenarioError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message(rock_scenario("[lattice]\n[time]\ndt = \"1 m\"\n")).find("time.dt"), std::string::npos);
  EXPECT_NE(message(rock_scenario("[lattice]\n[time]\ndt = \"fast s\"\n")).find("time.dt"), std::string::npos);
  EXPECT_NE(message("[lattice]\n[time]\ndt = \"1 s\"\n").find("needs [units]"), std::string::npos);
  EXPECT_NE(message(rock_scenario("[lattice]\n[friction]\nmu = \"0.5 m\"\n")).find("friction.mu"), std::string::npos);
  EXPECT_NE(message("[lattice]\n[units]\noutput = \"SI\"\n").find("units.output"), std::string::npos);
}

// Speed of a plane pulse along x in a long periodic strip (as in test_elastic.cpp), model units.
double pulse_speed(Config c, bool longitudinal) {
  c.lattice->nx = 600;
  c.lattice->ny = 4;
  c.boundary_x = c.boundary_y = Boundary::periodic;
  Simulation sim = make_simulation(c);
  auto& p = sim.model().particles;
  const double x0 = 300.0;
  for (std::size_t k = 0; k < p.size(); ++k)
    (longitudinal ? p.vx[k] : p.vy[k]) = 0.01 * std::exp(-0.5 * std::pow((p.x[k] - x0) / 6.0, 2));
  auto centroid = [&] {
    double w = 0, wx = 0;
    for (std::size_t k = 0; k < p.size(); ++k) {
      const double x = std::fmod(p.x[k] - sim.model().box.lo[0] + 10 * 600.0, 600.0) + sim.model().box.lo[0];
      if (x < x0) continue;
      const double e = p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k];
      w += e;
      wx += e * x;
    }
    return wx / w;
  };
  const double t1 = 40, t2 = 200;
  while (sim.time() < t1 - 1e-9) sim.step();
  const double c1 = centroid();
  while (sim.time() < t2 - 1e-9) sim.step();
  return (centroid() - c1) / (t2 - t1);
}

TEST(Units, RockLatticeCarriesWavesAtTheContinuumSpeedsInMetresPerSecond) {
  const Config c = parse_scenario_string(rock_scenario("[lattice]\n[time]\ndt = \"0.0225 us\"\n"));
  const double v_unit = c.units.length / c.units.time;  // m/s per r0/sqrt(m/k)
  const double vp = pulse_speed(c, true) * v_unit, vs = pulse_speed(c, false) * v_unit;
  const double vp_theory = std::sqrt(1.2 * E / rho), vs_theory = std::sqrt(0.4 * E / rho);
  std::printf("[ figures ] rock E 50 GPa, rho 2700, 1 mm grains, dt %.4g s: V_p %.1f m/s (continuum "
              "%.1f), V_s %.1f m/s (continuum %.1f)\n",
              c.dt * c.units.time, vp, vp_theory, vs, vs_theory);
  EXPECT_NEAR(vp / vp_theory, 1.0, 0.02);
  EXPECT_NEAR(vs / vs_theory, 1.0, 0.02);
}

TEST(Units, OutputInSIConvertsTimesAndEnergiesBack) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("lsm-units-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "rock.toml") << rock_scenario(
      "output = \"SI\"\n[lattice]\nnx = 8\nny = 8\n[boundary]\nx = \"periodic\"\ny = \"periodic\"\n"
      "[initial]\nvelocity_rms = \"0.1 m/s\"\n[time]\ndt = \"0.02 us\"\nsteps = 100\n"
      "[output]\nenergy_interval = 50\n");
  const std::string cmd = std::string(LSM_EXE) + " run " + (dir / "rock.toml").string() + " --out " +
                          (dir / "out").string() + " > /dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  std::stringstream summary, energy;
  summary << std::ifstream(dir / "out" / "summary.json").rdbuf();
  energy << std::ifstream(dir / "out" / "energy.csv").rdbuf();
  const std::string js = summary.str();
  EXPECT_NE(js.find("\"units\" : \"SI"), std::string::npos);
  // simulated_time = 100 steps of 0.02 us, in seconds.
  const auto at = js.find("\"simulated_time\" : ");
  ASSERT_NE(at, std::string::npos);
  EXPECT_NEAR(std::stod(js.substr(at + 19)), 100 * 0.02e-6, 1e-18);
  // Kinetic energy of the first row: 1/2 m v_rms^2 per particle, in J (64 particles of m).
  const Config c = parse_scenario_string(rock_scenario("[lattice]\n"));
  std::string line;
  std::getline(energy, line);
  std::getline(energy, line);
  std::stringstream row(line);
  std::string cell;
  for (int k = 0; k < 4; ++k) std::getline(row, cell, ',');
  EXPECT_NEAR(std::stod(cell), 0.5 * 64 * c.units.mass * 0.1 * 0.1, 1e-9 * c.units.mass);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace lsm
