#pragma once
// The force laws of MODEL.md section 2, each as a formula only; the loops live in stepper/forces.cpp.

namespace lsm {

// Bond, Eq. (1): force on i is k (r - r0) e with e = (x_j - x_i)/r; returns the factor s such that
// F_i = s * (x_j - x_i), and F_j = -F_i.
inline double bond_force_factor(double k, double r0, double r) { return k * (r - r0) / r; }
inline double bond_energy(double k, double r0, double r) { return 0.5 * k * (r - r0) * (r - r0); }

// Unbonded repulsion acts only while r < r0, with the same linear law as a compressed bond.
inline double repulsion_force_factor(double k, double r0, double r) {
  return r < r0 ? k * (r - r0) / r : 0.0;
}
inline double repulsion_energy(double k, double r0, double r) {
  return r < r0 ? 0.5 * k * (r0 - r) * (r0 - r) : 0.0;
}

// Viscosity, Eq. (2), by the trapezoid rule over a kick of length h: v_end solves
// m (v_end - v_start) = h (F - nu (v_start + v_end)/2). These are the closed-form coefficients
// v_end = a v_start + b F, and the kick's loss h nu |(v_start + v_end)/2|^2.
struct ViscousKick {
  double a, b;
  ViscousKick(double h, double nu, double inv_mass) {
    const double c = 0.5 * h * nu * inv_mass;
    a = (1.0 - c) / (1.0 + c);
    b = h * inv_mass / (1.0 + c);
  }
};

}  // namespace lsm
