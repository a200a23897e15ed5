#pragma once
// The model: particles, box, bonds and the loading that acts on them. Built once from a scenario
// (model/build.cpp); changed only by the stepper.
#include <algorithm>
#include <array>
#include <string>
#include <vector>

#include "lsm/core/box.hpp"
#include "lsm/core/particles.hpp"
#include "lsm/dem/dem_model.hpp"
#include "lsm/model/bonds.hpp"

namespace lsm {

// The part of a driver's velocity that is imposed: it ramps linearly from `from` (at time
// `ramp_start`) to `velocity` over `ramp_time`; a stage that changes the load starts a new ramp.
struct VelocityRamp {
  std::array<double, 2> velocity{0, 0};
  std::array<double, 2> from{0, 0};
  double ramp_start = 0.0, ramp_time = 0.0;

  double fraction(double t) const {
    const double s = t - ramp_start;
    return ramp_time > 0 && s < ramp_time ? std::max(0.0, s) / ramp_time : 1.0;
  }
  std::array<double, 2> at(double t) const {
    const double f = fraction(t);
    return {from[0] + f * (velocity[0] - from[0]), from[1] + f * (velocity[1] - from[1])};
  }
  // Integral of fraction() from ramp_start to t, exact for the linear ramp.
  double ramped(double t) const {
    const double s = std::max(0.0, t - ramp_start);
    if (ramp_time <= 0) return s;
    return s < ramp_time ? 0.5 * s * s / ramp_time : s - 0.5 * ramp_time;
  }
  // Mean velocity over [t0, t1]: the exact displacement over the step divided by its length.
  std::array<double, 2> mean(double t0, double t1) const {
    const double f = (ramped(t1) - ramped(t0)) / (t1 - t0);
    return {from[0] + f * (velocity[0] - from[0]), from[1] + f * (velocity[1] - from[1])};
  }
};

// Force control of a driver along its normal (MODEL.md section 5): one rigid body of mass `mass`
// pushed by `pressure * length` along `normal`, by the sample's forces and by gravity, optionally
// damped; `speed` is its velocity along `normal`.
struct NormalLoad {
  bool on = false;
  double pressure = 0.0, length = 1.0, mass = 1.0, damping = 0.0;
  double speed = 0.0;
  double force() const { return pressure * length; }
};

// A driving plate: particles moved as one rigid body. Without a normal load its velocity is
// imposed; with one, only the part along the plate (across `normal`) is.
struct Plate {
  std::string name;
  VelocityRamp drive;
  std::array<double, 2> normal{0, 1};   // unit; the pressure pushes along it
  NormalLoad load;
  std::vector<Index> members;
  double member_mass = 0;               // sum of the members' masses
  // The imposed velocity at the last full step: a change between steps (a script, a stage) makes
  // the driver jump, and the jump's kinetic energy is work done by the driver.
  std::array<double, 2> imposed{0, 0};
  std::array<double, 2> force{0, 0};    // on the plate from the sample, at the last full step
  std::array<double, 2> displacement{0, 0};  // since t = 0

  std::array<double, 2> tangent() const { return {-normal[1], normal[0]}; }
};

// A flat rigid wall of infinite mass: the line through point + velocity t with unit normal n,
// pushing particles on its +n side with the repulsion law (contact distance R_i) and holding them
// with the friction law. Its tangent is n rotated by +90 degrees.
// With a normal load the wall's velocity is along its line only, and `offset` is how far the
// load has moved it along the normal.
struct Wall {
  std::string name;
  std::array<double, 2> point{0, 0};
  std::array<double, 2> normal{0, 1};
  std::array<double, 2> velocity{0, 0};
  double k = 1.0, mu_s = 0.0, mu_d = 0.0;
  NormalLoad load;
  double offset = 0.0;
  std::array<double, 2> displacement{0, 0};  // since t = 0

  std::array<double, 2> tangent() const { return {-normal[1], normal[0]}; }
  // Signed distance of a point from the wall's line at time t.
  double distance(double x, double y, double t) const {
    return (x - point[0] - velocity[0] * t) * normal[0] + (y - point[1] - velocity[1] * t) * normal[1] - offset;
  }
  // The wall's full velocity: imposed along its line, and its normal motion under a load.
  std::array<double, 2> full_velocity() const {
    return {velocity[0] + load.speed * normal[0], velocity[1] + load.speed * normal[1]};
  }
};

// How the specimen was made, for the log and summary.json: its solid fraction (disc area over the
// region's) and mean coordination (2 bonds / particles) at t = 0.
struct SpecimenFigures {
  std::string source = "listed";   // lattice, random, csv, esys, listed
  double solid_fraction = 0;       // 0 when there is no region to refer it to
  double coordination = 0;
  double max_overlap = 0;          // largest (R_i + R_j - r) / (R_i + R_j) of any pair at t = 0
  std::int64_t relax_iterations = 0;
  double seconds = 0;              // to make it
};

struct Model {
  ParticleStore particles;
  Box box;
  BondList bonds;
  BrokenPairs broken;
  std::vector<Plate> plates;

  std::vector<Wall> walls;

  double contact_k = 1.0;                    // stiffness of unbonded repulsion
  double mu_s = 0.0, mu_d = 0.0;             // friction between unbonded particles
  std::array<double, 2> gravity{0, 0};       // body force per unit mass
  std::array<double, 2> cell_strain_rate{0, 0};  // engineering strain rate of a periodic cell
  std::array<double, 2> cell_length0{0, 0};      // cell lengths at t = 0, for the strain rate
  double typical_spacing = 1.0;              // mean contact distance, the length scale of checks
  std::int64_t initial_bonds = 0;
  SpecimenFigures specimen;
  DemModel dem;                              // the comparison model (dem/), off for the lattice solid model
};

}  // namespace lsm
