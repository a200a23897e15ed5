#pragma once
// The Cundall-Strack DEM of MODEL.md section 7, as data: its parameters, and the shear and bending
// state of its parallel bonds, kept index for index beside the model's BondList (whose normal
// spring k (r - r0) is the parallel bond's normal part).
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

namespace lsm {

struct DemParams {
  bool on = false;           // model = "dem": rotating discs, shear springs, parallel bonds
  double kn = 1.0;           // normal stiffness of contacts and bonds
  double ks = 0.5;           // shear stiffness of contacts and bonds
  double mu = 0.5;           // Coulomb cap of the contacts' shear spring: |F_s| <= mu F_n
  double bending = 1.0;      // bond moment stiffness k_b = bending * kn * w^2 / 12 (w the bond width)
  double tensile = std::numeric_limits<double>::infinity();  // bond tensile strength (force / width)
  double shear = std::numeric_limits<double>::infinity();    // bond shear strength (force / width)
};

// Per bond, parallel to BondList: the bond's direction at rest (ex0, ey0), the arms a_i, a_j from
// the centres to the contact point (a_i + a_j = r0, in proportion to the radii), the width w of
// the parallel bond (2 min(R_i, R_j)), the orientations of i and j when it was made, and the
// strengths. Removed with the same swap as BondList::remove.
struct DemBonds {
  std::vector<double> ex0, ey0, arm_i, arm_j, width, theta_i0, theta_j0, tensile, shear;

  std::size_t size() const { return ex0.size(); }
  void add(double ex, double ey, double ai, double aj, double w, double ti, double tj, double st,
           double ss) {
    ex0.push_back(ex); ey0.push_back(ey); arm_i.push_back(ai); arm_j.push_back(aj);
    width.push_back(w); theta_i0.push_back(ti); theta_j0.push_back(tj); tensile.push_back(st);
    shear.push_back(ss);
  }
  void remove(std::size_t b) {
    for (auto* v : {&ex0, &ey0, &arm_i, &arm_j, &width, &theta_i0, &theta_j0, &tensile, &shear}) {
      (*v)[b] = v->back();
      v->pop_back();
    }
  }
  void clear() {
    for (auto* v : {&ex0, &ey0, &arm_i, &arm_j, &width, &theta_i0, &theta_j0, &tensile, &shear}) v->clear();
  }
};

struct DemModel {
  DemParams params;
  DemBonds bonds;
};

}  // namespace lsm
