#pragma once
// The model: particles, box, bonds and the loading that acts on them. Built once from a scenario
// (model/build.cpp); changed only by the stepper.
#include <array>
#include <string>
#include <vector>

#include "lsm/core/box.hpp"
#include "lsm/core/particles.hpp"
#include "lsm/model/bonds.hpp"

namespace lsm {

// Particles whose velocity is imposed: v(t) = velocity * min(1, t / ramp_time).
struct PrescribedGroup {
  std::string name;
  std::array<double, 2> velocity{0, 0};
  double ramp_time = 0.0;
  std::vector<Index> members;
  // The velocity imposed at the last full step: a script that changes `velocity` between steps
  // makes the driver jump, and the jump's kinetic energy is work done by the driver.
  std::array<double, 2> imposed{0, 0};

  double ramp(double t) const { return ramp_time > 0 && t < ramp_time ? t / ramp_time : 1.0; }
  // Displacement from time 0 to t, exact for the linear ramp.
  double travelled(double t) const {
    if (ramp_time <= 0) return t;
    return t < ramp_time ? 0.5 * t * t / ramp_time : t - 0.5 * ramp_time;
  }
};

// A flat rigid wall of infinite mass: the line through point + velocity t with unit normal n,
// pushing particles on its +n side with the repulsion law (contact distance R_i) and holding them
// with the friction law. Its tangent is n rotated by +90 degrees.
struct Wall {
  std::string name;
  std::array<double, 2> point{0, 0};
  std::array<double, 2> normal{0, 1};
  std::array<double, 2> velocity{0, 0};
  double k = 1.0, mu_s = 0.0, mu_d = 0.0;

  std::array<double, 2> tangent() const { return {-normal[1], normal[0]}; }
  // Signed distance of a point from the wall's line at time t.
  double distance(double x, double y, double t) const {
    return (x - point[0] - velocity[0] * t) * normal[0] + (y - point[1] - velocity[1] * t) * normal[1];
  }
};

struct Model {
  ParticleStore particles;
  Box box;
  BondList bonds;
  BrokenPairs broken;
  std::vector<PrescribedGroup> prescribed;

  std::vector<Wall> walls;

  double contact_k = 1.0;                    // stiffness of unbonded repulsion
  double mu_s = 0.0, mu_d = 0.0;             // friction between unbonded particles
  std::array<double, 2> gravity{0, 0};       // body force per unit mass
  std::array<double, 2> cell_strain_rate{0, 0};  // engineering strain rate of a periodic cell
  std::array<double, 2> cell_length0{0, 0};      // cell lengths at t = 0, for the strain rate
  double typical_spacing = 1.0;              // mean contact distance, the length scale of checks
  std::int64_t initial_bonds = 0;
};

}  // namespace lsm
