// Driving plates (MODEL.md section 5): a plate under constant pressure settles where the block's
// stiffness balances it, walls likewise, the work of the load is booked, and stages change the
// loading in order.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <fstream>
#include <sstream>

#include "lsm/core/error.hpp"
#include "lsm/energy/energy.hpp"
#include "process_support.hpp"
#include "support.hpp"

namespace lsm {
namespace {

constexpr double row = std::numbers::sqrt3 / 2;          // spacing of the lattice rows
constexpr double p_modulus = 3.0 * std::numbers::sqrt3 / 4;  // lambda + 2 mu: uniaxial strain

// A block periodic in x, free in y, bottom row held by a plate.
Config block(int nx, int ny) {
  Config c;
  c.lattice = LatticeConfig{.nx = nx, .ny = ny};
  c.boundary_x = Boundary::periodic;
  c.viscosity = 0.3;
  c.energy_interval = 100;
  c.plates = {PlateSpec{.name = "bottom", .region = {-1, -0.1, nx + 1.0, 0.1}}};
  return c;
}

// The top row as a plate pushed down by `pressure`: it settles where the block, in uniaxial strain
// (no lateral strain in a periodic cell), carries the load: dy = -P H / (lambda + 2 mu).
TEST(Plates, PressurePlateSettlesOnTheUniaxialStrainOfTheBlock) {
  const int nx = 8, ny = 9;
  const double P = 1e-3, H = (ny - 1) * row;
  for (const double plate_mass : {-1.0, 20.0}) {  // the particles' mass, and a heavier plate
    Config c = block(nx, ny);
    PlateSpec top{.name = "top", .region = {-1, H - 0.1, nx + 1.0, H + 0.1}};
    top.pressure = P;
    top.normal = {{0, -1}};
    top.damping = 2.0;
    if (plate_mass > 0) top.mass = plate_mass;
    c.plates.push_back(top);
    Simulation sim = make_simulation(c);
    EXPECT_DOUBLE_EQ(sim.model().plates[1].load.length, nx);  // the periodic box length
    EnergyBalance bal;
    bal.update(sim.energy());
    for (int n = 0; n < 6000; ++n) {
      sim.step(n % 100 == 0);
      if (n % 100 == 0) bal.update(sim.energy());
    }
    bal.update(sim.energy());
    const auto top_state = sim.driver_state("top");
    const double expected = -P * H / p_modulus;
    std::printf("[ figures ] plate mass %g: settled displacement %.6e (expected %.6e, ratio %.5f), "
                "force on plate %.6e vs P L %.6e, balance error max %.2e\n",
                sim.model().plates[1].load.mass, top_state.displacement[1], expected,
                top_state.displacement[1] / expected, top_state.force[1], P * nx, bal.max_corrected());
    EXPECT_NEAR(top_state.displacement[1] / expected, 1.0, 0.01);
    EXPECT_NEAR(top_state.force[1], P * nx, 1e-3 * P * nx);  // the block pushes back with P L
    EXPECT_EQ(top_state.displacement[0], 0.0);              // x held: velocity along the plate imposed
    EXPECT_LT(bal.max_corrected(), 1e-3);
    // Work of the load = P L times its travel, all of it booked.
    EXPECT_NEAR(sim.accounts().work, P * nx * -top_state.displacement[1], 1e-9);
  }
}

// The same load through a wall: the wall also compresses its own contacts (P r0 / k_wall per
// particle, at both ends when the bottom is a wall too).
TEST(Plates, PressureWallSettlesOnTheBlockAndItsContacts) {
  const int nx = 8, ny = 9;
  const double P = 1e-3, H = (ny - 1) * row;
  Config c = block(nx, ny);
  c.plates.clear();
  c.walls = {WallSpec{.name = "floor", .point = {0, -0.5}, .normal = {0, 1}},
             WallSpec{.name = "lid", .point = {0, H + 0.5}, .normal = {0, -1}}};
  c.walls[1].pressure = P;
  c.walls[1].mass = 8.0;
  c.walls[1].damping = 2.0;
  Simulation sim = make_simulation(c);
  EnergyBalance bal;
  bal.update(sim.energy());
  for (int n = 0; n < 8000; ++n) {
    sim.step(n % 100 == 0);
    if (n % 100 == 0) bal.update(sim.energy());
  }
  const auto lid = sim.driver_state("lid");
  // Per particle the wall carries P r0 (one particle per r0 of a row), so each contact closes P / k.
  const double expected = -(P * H / p_modulus + 2 * P / c.contact_k);
  std::printf("[ figures ] wall settled at %.6e (expected %.6e, ratio %.5f), balance error max %.2e\n",
              lid.displacement[1], expected, lid.displacement[1] / expected, bal.max_corrected());
  EXPECT_NEAR(lid.displacement[1] / expected, 1.0, 0.01);
  EXPECT_NEAR(lid.force[1], P * nx, 1e-3 * P * nx);
  EXPECT_LT(bal.max_corrected(), 1e-3);
}

// A heavier plate under the same load reaches the same place: only the time to get there differs.
// And a plate's velocity ramp moves it by exactly the integral of the ramp.
TEST(Plates, VelocityRampMovesThePlateByItsIntegral) {
  Config c = block(8, 4);
  c.plates[0].velocity = {0.01, 0};
  c.plates[0].ramp_time = 10.0;
  c.dt = 0.1;
  Simulation sim = make_simulation(c);
  for (int n = 0; n < 300; ++n) sim.step();  // t = 30: 10 of ramp (0.05) + 20 at speed (0.2)
  EXPECT_NEAR(sim.driver_state("bottom").displacement[0], 0.25, 1e-12);
  sim.set_velocity("bottom", {0.0, 0.0}, 10.0);  // and back to rest over 10
  for (int n = 0; n < 200; ++n) sim.step();
  EXPECT_NEAR(sim.driver_state("bottom").displacement[0], 0.30, 1e-12);
  EXPECT_THROW(sim.set_velocity("nobody", {0, 0}), InputError);
}

class Stages : public test::TempDirTest {};

constexpr const char* staged = R"(
[lattice]
nx = 8
ny = 9
[boundary]
x = "periodic"
[viscosity]
nu = 0.3
[output]
energy_interval = 50
[[plate]]
name = "bottom"
region = [-1, -0.1, 9, 0.1]
[[plate]]
name = "top"
region = [-1, 6.8, 9, 7.0]
normal = [0, -1]
damping = 2.0
[[stage]]
name = "consolidate"
steps = 20000
until = "settled"
settle_speed = 1e-6
[[stage.load]]
plate = "top"
pressure = 1e-3
[[stage]]
name = "shear"
steps = 100000
until = "displacement"
plate = "bottom"
displacement = 0.5
[[stage.load]]
plate = "bottom"
velocity = [0.01, 0]
ramp_time = 5.0
)";

TEST_F(Stages, ConsolidateUntilSettledThenShearForADisplacement) {
  const auto file = dir() / "staged.toml";
  { std::ofstream(file) << staged; }
  const auto r = test::run_lsm(dir(), "run " + test::quote(file.string()) + " -o out");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("stage 2 'shear' from step"), std::string::npos) << r.err;
  // plates.csv: the bottom plate's x at the end is 0.5 to within one step's travel; the top
  // plate went down (consolidated) and never moved in x.
  std::istringstream in(test::read_text(dir() / "out" / "plates.csv"));
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "step,time,plate,x,y,vx,vy,fx,fy");
  double bottom_x0 = 0, bottom_x = 0, top_x0 = -1, top_x = 0, top_y0 = 0, top_y = 0;
  int rows = 0;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string step, time, name, x, y;
    std::getline(ss, step, ','); std::getline(ss, time, ','); std::getline(ss, name, ',');
    std::getline(ss, x, ','); std::getline(ss, y, ',');
    if (name == "bottom") { if (rows < 2) bottom_x0 = std::stod(x); bottom_x = std::stod(x); }
    if (name == "top") {
      if (top_x0 < 0) { top_x0 = std::stod(x); top_y0 = std::stod(y); }
      top_x = std::stod(x); top_y = std::stod(y);
    }
    ++rows;
  }
  std::printf("[ figures ] bottom plate travel %.6f (stage end at 0.5), top plate dy %.4e\n",
              bottom_x - bottom_x0, top_y - top_y0);
  EXPECT_GE(bottom_x - bottom_x0, 0.5 - 1e-12);
  EXPECT_LE(bottom_x - bottom_x0, 0.5 + 0.01 * 0.2 + 1e-12);
  EXPECT_EQ(top_x, top_x0);
  EXPECT_LT(top_y - top_y0, -1e-3);
}

TEST_F(Stages, BadStagesAreRefusedWithOneLine) {
  struct Case { std::string edit, message; };
  const std::vector<Case> cases = {
      {"[time]\nsteps = 10\n", "time.steps: not used when [[stage]] entries are given"},
      {"[[stage]]\nname = \"x\"\nsteps = 5\n[[stage.load]]\nplate = \"nobody\"\n",
       "stage[2].load[0].plate: no plate or wall is named 'nobody'"},
      {"[[stage]]\nname = \"y\"\nsteps = 5\nuntil = \"displacement\"\n",
       "stage[2].plate: needed with until = \"displacement\""},
  };
  for (const Case& k : cases) {
    const auto file = dir() / "bad.toml";
    { std::ofstream(file) << staged << k.edit; }
    const auto r = test::run_lsm(dir(), "run " + test::quote(file.string()) + " -o bad");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find(k.message), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir() / "bad" / "summary.json"));
  }
}

}  // namespace
}  // namespace lsm
