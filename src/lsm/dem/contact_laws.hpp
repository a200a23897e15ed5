#pragma once
// The force laws of the Cundall-Strack DEM (MODEL.md section 7), each as a formula only; the loops
// live in dem/dem_forces.cpp.
#include <algorithm>
#include <cmath>

namespace lsm {

// Incremental shear spring capped by Coulomb friction. f_old is the shear force (on j along the
// contact tangent) at the last positions, ds = dt u the tangential displacement of the contact
// point since then. The new force is f_old - ks ds, capped at mu fn. The heat is what the
// particles did on the spring over the step (the trapezoid the integrator uses, -(f_old + f) ds / 2)
// less the change of its stored energy f^2 / (2 ks): zero while it holds, the slip's work when it
// slips.
struct ShearUpdate {
  double force = 0, heat = 0;
};
inline ShearUpdate shear_spring_update(double f_old, double ds, double ks, double cap) {
  if (ks == 0) return {0.0, 0.0};  // no shear spring, no friction
  const double trial = f_old - ks * ds;
  if (std::abs(trial) <= cap) return {trial, 0.0};
  const double f = std::copysign(cap, trial);
  return {f, -(f_old + f) * (f - trial) / (2.0 * ks)};
}
inline double shear_spring_energy(double f, double ks) { return ks > 0 ? f * f / (2.0 * ks) : 0.0; }

// Parallel bond (total form): normal stretch r - r0, shear s = r0 phi - a_i dtheta_i - a_j dtheta_j
// (phi the bond's turn from its rest direction, dtheta a disc's turn since the bond was made),
// bending beta = dtheta_j - dtheta_i. Energy 1/2 kn (r - r0)^2 + 1/2 ks s^2 + 1/2 kb beta^2, so the
// bond is conservative; a rigid motion of the pair leaves s and beta at zero.
inline double bond_bending_stiffness(double kn, double bending, double width) {
  return bending * kn * width * width / 12.0;
}
// Strength of a parallel bond of width w (per unit thickness): the largest tensile stress of the
// section (normal force and moment, beam theory: F_n / w + 6 |M| / w^2) and the mean shear stress
// |F_s| / w, combined on an ellipse: it breaks when (sigma / tensile)^2 + (tau / shear)^2 >= 1.
inline double bond_failure_index(double fn_tension, double fs, double moment, double width,
                                 double tensile, double shear) {
  const double sigma = std::max(0.0, fn_tension / width + 6.0 * std::abs(moment) / (width * width));
  const double tau = std::abs(fs) / width;
  const double a = sigma / tensile, b = tau / shear;
  return a * a + b * b;
}

}  // namespace lsm
